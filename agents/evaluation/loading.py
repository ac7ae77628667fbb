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
from agents.evaluation.env_factory import make_env
from agents.evaluation.priors import interface_of, with_shared
from agents.evaluation.scenarios import EVAL_ENV
from agents.evaluation.specs import AgentSpec
from agents.evaluation.zoo import zoo_run
from agents.plan_only import PlanOnlyAgent
from agents.training.checkpoints import (
    find_checkpoint,
    is_train_run,
    load_model,
    load_vecnormalize,
    read_run_config,
    run_dir_of,
    vecnormalize_path,
)
from agents.training.safe_checkpoint import has_safe, load_safe, require_trusted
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
    """``(model file, config, training env config)`` of a checkpoint: a ``train.py`` run
    directory or a model in one (its ``config.json``), or an rl-zoo3 run or its model zip
    (:func:`agents.evaluation.zoo.zoo_run`: the same config from its ``args.yml`` and
    ``config.yml``); a run older than ``env_config`` gets it rebuilt from its env id and kwargs.

    Raises:
        CheckpointError: ``path`` is neither layout (the message says what was looked for).
    """
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} does not exist")
    if is_train_run(path):
        model_path = find_checkpoint(path)
        cfg = read_run_config(run_dir_of(model_path))
    else:
        zoo = zoo_run(path)
        if zoo is None:
            raise CheckpointError(
                f"{path} is neither a train.py run (config.json in it, or beside or above its "
                "model zip) nor an rl-zoo3 run (a folder with <env-name>.zip or best_model.zip "
                "and <env-name>/args.yml)"
            )
        model_path, cfg = zoo.model, zoo.config
    trained = cfg.get("env_config") or {}
    if not trained:
        base = gym.spec(cfg["env"]).kwargs or {}
        trained = config_as_json(make_config(None, **{**base, **cfg.get("env_kwargs", {})}))
    return model_path, cfg, trained


def training_env_config(path: str | Path) -> dict[str, Any]:
    """The env config (JSON layout) a checkpoint was trained with; :class:`CheckpointError`
    naming the file if it cannot be found or read."""
    return _run_config(path)[2]


def _load_policy(model_path: Path, algo: str | None, venv_env, trusted: bool):
    """``(policy with predict, normalize_obs or None, env steps)``: the safe files where they
    exist (no pickle is read), else the SB3 zip and VecNormalize pickle, which ``trusted`` must
    allow (:func:`agents.training.safe_checkpoint.require_trusted` decided it)."""
    if has_safe(model_path):
        safe = load_safe(model_path)
        return safe, (safe.normalize_obs if safe.normalize else None), safe.num_timesteps
    if not trusted:
        raise CheckpointError(f"{model_path}: loading its pickles was not allowed")
    from stable_baselines3.common.vec_env import DummyVecEnv

    model = load_model(model_path, algo, device="cpu")
    vn = load_vecnormalize(model_path, DummyVecEnv([lambda: venv_env]))
    return model, (vn.normalize_obs if vn is not None else None), int(model.num_timesteps)


def load_agent_spec(path: str | Path, probe_env: gym.Env, trust_pickle: bool = False) -> AgentSpec:
    """Resolve, load and check a checkpoint (a run directory or a model zip) against
    ``probe_env`` (the evaluation env); raises :class:`CheckpointError` naming the file.

    Its safe files are loaded where they exist; a pickle-based checkpoint only if this machine
    wrote its run or ``trust_pickle`` (checked before any pickle is read)."""
    model_path, cfg, trained = _run_config(path)
    algo = cfg.get("algo")
    safe = has_safe(model_path)
    if not safe:
        require_trusted(model_path, cfg, trust_pickle)
        npath = vecnormalize_path(model_path)
        if (cfg.get("hyperparams") or {}).get("normalize") and not npath.exists():
            raise CheckpointError(
                f"checkpoint {model_path} was trained with VecNormalize but {npath} is missing"
            )
    model, _, steps = _load_policy(model_path, algo, probe_env, trusted=True)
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
    run_dir = run_dir_of(model_path) if is_train_run(model_path) else model_path.parent
    stem = model_path.stem
    npath = vecnormalize_path(model_path)
    return AgentSpec(
        # the final model by its run's name (rl-zoo3's is <env-name>.zip in <env-name>_<n>/)
        name=run_dir.name
        if stem in ("final_model", run_dir.name.rpartition("_")[0])
        else f"{run_dir.name}/{stem}",
        path=str(model_path),
        algo=algo,
        vecnormalize=str(npath) if npath.exists() and not safe else None,
        env=cfg.get("env"),
        env_config=trained,
        num_timesteps=steps,
        preset=preset_name(trained["controller"]) if "controller" in trained else None,
        pickle_allowed=not safe,
    )


def checkpoint_interface(path: str | Path) -> dict[str, Any]:
    """The control interface of checkpoint ``path`` ({} where its config cannot be read:
    :func:`load_agent_spec` then names the problem)."""
    try:
        return interface_of(training_env_config(path))
    except CheckpointError:
        return {}


def load_checkpoints(
    paths: list[str | Path],
    robot,
    env_kwargs: dict[str, Any] | None = None,
    trust_pickle: bool = False,
) -> tuple[list[AgentSpec], list[dict[str, Any]]]:
    """``(specs, interfaces)`` of checkpoints: each checked against the env it will act in, its
    own control interface and prior with ``env_kwargs`` (every agent's options) on top;
    ``trust_pickle``: pickle-based checkpoints of runs this machine did not write load too."""
    specs, interfaces = [], []
    for path in paths:
        interfaces.append(with_shared(checkpoint_interface(path), env_kwargs))
        probe = make_env(EVAL_ENV, interfaces[-1], robot)
        try:
            specs.append(load_agent_spec(path, probe, trust_pickle))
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
        model, normalize, _ = _load_policy(Path(spec.path), spec.algo, env, spec.pickle_allowed)
        _LOADED[spec.path] = (model, normalize)
    model, normalize = _LOADED[spec.path]
    return model.predict, normalize
