"""Checkpoints as evaluation agents: resolved, checked against the env they act in, loaded once
per process.

A checkpoint is a ``train.py`` run directory or a model zip in one; its ``config.json`` gives
the algorithm, the env and the env config it was trained with (:func:`training_env_config`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.evaluation.configs import config_as_json
from agents.evaluation.episode import make_env
from agents.evaluation.priors import interface_of, with_shared
from agents.evaluation.scenarios import EVAL_ENV
from agents.evaluation.specs import AgentSpec
from agents.plan_only import PlanOnlyAgent
from agents.training.checkpoints import (
    find_checkpoint,
    load_model,
    load_vecnormalize,
    read_run_config,
    run_dir_of,
    vecnormalize_path,
)
from lipgym.control import preset_name
from lipgym.envs import make_config
from lipgym.errors import CheckpointError

__all__ = [
    "agent_policy",
    "checkpoint_interface",
    "clear_cache",
    "init_worker",
    "load_agent_spec",
    "load_checkpoints",
    "shipped_checkpoints",
    "training_env_config",
]


def shipped_checkpoints(root: str | Path) -> list[Path]:
    """The run directories under ``root`` (itself if it is one); [] if there are none."""
    root = Path(root)
    if not root.is_dir():
        return []
    if (root / "config.json").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "config.json").exists())


def _run_config(path: str | Path) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    """``(model zip, config.json, training env config)`` of a checkpoint (a run directory or a
    model zip); a run older than ``env_config`` gets it rebuilt from its env id and kwargs."""
    model_path = find_checkpoint(path)
    cfg = read_run_config(run_dir_of(model_path))
    trained = cfg.get("env_config") or {}
    if not trained:
        base = gym.spec(cfg["env"]).kwargs or {}
        trained = config_as_json(make_config(None, **{**base, **cfg.get("env_kwargs", {})}))
    return model_path, cfg, trained


def training_env_config(path: str | Path) -> dict[str, Any]:
    """The env config (JSON layout) a checkpoint was trained with; :class:`CheckpointError`
    naming the file if it cannot be found or read."""
    return _run_config(path)[2]


def load_agent_spec(path: str | Path, probe_env: gym.Env) -> AgentSpec:
    """Resolve, load and check a checkpoint (a run directory or a model zip) against
    ``probe_env`` (the evaluation env); raises :class:`CheckpointError` naming the file."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    model_path, cfg, trained = _run_config(path)
    algo = cfg.get("algo")
    model = load_model(model_path, algo, device="cpu")
    for what in ("action_space", "observation_space"):  # the action size sets both
        got = getattr(model, what).shape
        want = getattr(probe_env, what).shape
        if got != want:
            ev = probe_env.unwrapped.config
            raise CheckpointError(
                f"checkpoint {model_path} does not fit the evaluation env {EVAL_ENV}: "
                f"{what} {got} in the checkpoint vs {want} here (trained with "
                f"action={trained.get('action')!r}, prior={trained.get('prior')!r}; "
                f"evaluating action={ev.action!r}, prior={ev.prior!r}); pass the training "
                f"options with --env-kwargs (e.g. action={trained.get('action')})"
            )
    npath = vecnormalize_path(model_path)
    if (cfg.get("hyperparams") or {}).get("normalize") and not npath.exists():
        raise CheckpointError(
            f"checkpoint {model_path} was trained with VecNormalize but {npath} is missing"
        )
    load_vecnormalize(model_path, DummyVecEnv([lambda: probe_env]))  # checks it loads and fits
    run_dir = run_dir_of(model_path)
    stem = model_path.stem
    return AgentSpec(
        name=run_dir.name if stem == "final_model" else f"{run_dir.name}/{stem}",
        path=str(model_path),
        algo=algo,
        vecnormalize=str(npath) if npath.exists() else None,
        env=cfg.get("env"),
        env_config=trained,
        num_timesteps=int(model.num_timesteps),
        preset=preset_name(trained["controller"]) if "controller" in trained else None,
    )


def checkpoint_interface(path: str | Path) -> dict[str, Any]:
    """The control interface of checkpoint ``path`` ({} where its config cannot be read:
    :func:`load_agent_spec` then names the problem)."""
    try:
        return interface_of(training_env_config(path))
    except CheckpointError:
        return {}


def load_checkpoints(
    paths: list[str | Path], robot, env_kwargs: dict[str, Any] | None = None
) -> tuple[list[AgentSpec], list[dict[str, Any]]]:
    """``(specs, interfaces)`` of checkpoints: each checked against the env it will act in, its
    own control interface and prior with ``env_kwargs`` (every agent's options) on top."""
    specs, interfaces = [], []
    for path in paths:
        interfaces.append(with_shared(checkpoint_interface(path), env_kwargs))
        probe = make_env(EVAL_ENV, interfaces[-1], robot)
        try:
            specs.append(load_agent_spec(path, probe))
        finally:
            probe.close()
    return specs, interfaces


_LOADED: dict[str, tuple[Any, Any]] = {}  # per process: checkpoint path → (model, VecNormalize)


def clear_cache() -> None:
    """Forget the models loaded in this process (each worker loads its own)."""
    _LOADED.clear()


def init_worker() -> None:
    """Initializer of an evaluation worker process: one torch thread, its own models."""
    import torch

    torch.set_num_threads(1)
    clear_cache()


def agent_policy(spec: AgentSpec, env: gym.Env):
    """``(predict, normalize)`` of an agent for ``env``: its SB3 ``predict`` (or plan-only's) and
    its frozen VecNormalize's ``normalize_obs`` (None without one); loaded once per process."""
    if spec.path is None:
        return PlanOnlyAgent(env.action_space).predict, None
    if spec.path not in _LOADED:
        from stable_baselines3.common.vec_env import DummyVecEnv

        model = load_model(spec.path, spec.algo, device="cpu")
        vn = load_vecnormalize(Path(spec.path), DummyVecEnv([lambda: env]))
        _LOADED[spec.path] = (model, vn)
    model, vn = _LOADED[spec.path]
    return model.predict, (vn.normalize_obs if vn is not None else None)
