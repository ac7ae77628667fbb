"""Evaluation of residual-policy checkpoints against the plan-only baseline (used by evaluate.py).

A **scenario** is an env id, config overrides and the episodes' seeds; a push scenario also has
impulse levels and push directions. Every episode is fully determined by (scenario, level,
episode index, base seed): its seed is ``episode_seed(seed, i)`` (the same for every agent,
scenario and level: paired comparisons) and a fresh env is built for it, so results do not
depend on which worker process ran it or in which order.

Per (agent, scenario) metrics: :mod:`agents.metrics`.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

import lipgym
from agents.checkpoints import (
    CheckpointError,
    find_checkpoint,
    load_model,
    load_vecnormalize,
    run_dir_of,
    vecnormalize_path,
)
from agents.metrics import aggregate, impulse_at_50, impulse_at_50_bounds
from agents.plan_only import PlanOnlyAgent
from agents.report import print_report, write_csv, write_plots
from agents.scenarios import (
    EVAL_ENV,
    METRICS,
    SUITES,
    G,
    Scenario,
    build_suite,
    episode_seed,
)
from lipgym.control import ControllerConfig
from lipgym.envs import make_config
from lipgym.envs.config import PerturbationConfig, RewardWeights, WalkEnvConfig
from lipgym.walk import path_length

__all__ = [
    "EVAL_ENV",
    "INTERFACE_FIELDS",
    "METRICS",
    "PLAN_ONLY",
    "PLAN_ONLY_STEP_ADJUST",
    "STEP_ADJUST",
    "SUITES",
    "AgentSpec",
    "Scenario",
    "agent_interface",
    "agent_policy",
    "aggregate",
    "baseline_agents",
    "build_suite",
    "checkpoint_interface",
    "clear_cache",
    "config_as_json",
    "config_diff",
    "dotted",
    "episode_seed",
    "impulse_at_50",
    "impulse_at_50_bounds",
    "init_worker",
    "interface_of",
    "load_agent_spec",
    "load_checkpoints",
    "make_env",
    "print_report",
    "run_episode",
    "training_env_config",
    "unique_names",
    "uses_step_adjust",
    "versions",
    "write_csv",
    "write_plots",
]

_GROUPS = {
    "reward": {f.name for f in dataclasses.fields(RewardWeights)},
    "perturbation": {f.name for f in dataclasses.fields(PerturbationConfig)},
}


def dotted(key: str) -> str:
    """The dotted field name of a flat override (``push`` → ``perturbation.push``)."""
    if "." in key or key in {f.name for f in dataclasses.fields(WalkEnvConfig)}:
        return key
    return next((f"{g}.{key}" for g, names in _GROUPS.items() if key in names), key)


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def config_as_json(cfg: WalkEnvConfig) -> dict[str, Any]:
    """The config as config.json stores it (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def config_diff(
    trained: dict[str, Any], evaluated: dict[str, Any], exempt: set[str] = frozenset()
) -> list[dict[str, Any]]:
    """Field-by-field differences ``[{"field", "trained", "evaluated"}]`` of two configs (as
    dicts), skipping fields named in ``exempt`` (dotted; a group name exempts its fields)."""
    a, b = _flatten(trained), _flatten(evaluated)
    out = []
    for k in sorted(set(a) | set(b)):
        if any(k == e or k.startswith(e + ".") for e in exempt):
            continue
        va, vb = a.get(k, "<missing>"), b.get(k, "<missing>")
        if va != vb:
            out.append({"field": k, "trained": va, "evaluated": vb})
    return out


# ---------------------------------------------------------------------- agents
@dataclass(frozen=True)
class AgentSpec:
    """An agent to evaluate: the plan-only baseline (``path`` None) or an SB3 checkpoint."""

    name: str
    path: str | None = None
    algo: str | None = None
    vecnormalize: str | None = None
    env: str | None = None
    env_config: dict[str, Any] | None = None
    num_timesteps: int | None = None

    def describe(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "env_config"}


PLAN_ONLY = AgentSpec(PlanOnlyAgent.name)

#: the plan-only controller with its online step adjustment on (the prior of a checkpoint trained
#: with ``controller.step_adjust.enabled=true``): the baseline that tells what such a residual
#: adds to the controller it acts on, beside :data:`PLAN_ONLY` (the controller as registered)
PLAN_ONLY_STEP_ADJUST = AgentSpec(
    f"{PlanOnlyAgent.name}+step-adjust",
    env_config={"controller": {"step_adjust": {"enabled": True}}},  # STEP_ADJUST, nested
)


def _run_config(path: str | Path) -> tuple[Path, dict[str, Any], dict[str, Any]]:
    """``(model zip, config.json, training env config)`` of a checkpoint (a run directory or a
    model zip); a run older than ``env_config`` gets it rebuilt from its env id and kwargs."""
    model_path = find_checkpoint(path)
    cfg_path = run_dir_of(model_path) / "config.json"
    try:
        cfg = json.loads(cfg_path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"cannot read {cfg_path}: {exc}") from exc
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
    return AgentSpec(
        name=f"{run_dir_of(model_path).name}/{model_path.stem}",
        path=str(model_path),
        algo=algo,
        vecnormalize=str(npath) if npath.exists() else None,
        env=cfg.get("env"),
        env_config=trained,
        num_timesteps=int(model.num_timesteps),
    )


#: the control-interface options a checkpoint is evaluated with, taken from its training config
#: (a scratch policy trained with ``prior="none"`` must act through that prior), unless
#: ``--env-kwargs`` sets them
INTERFACE_FIELDS = (
    "prior",
    "action",
    "residual_scale",
    "none_action_scale",
    "plan_zmp_scale",
    "plan_step_scale",
)


#: the option that turns the controller's online step adjustment on (a dotted env option)
STEP_ADJUST = "controller.step_adjust.enabled"
_STEP_ADJUST_PREFIX = "controller.step_adjust."
_CONTROLLER_PREFIX = "controller."


def _leaf_defaults(cls: type, prefix: str) -> dict[str, Any]:
    """``{dotted path: default}`` of every leaf field of a (nested) config dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        value = getattr(cls(), f.name)
        if dataclasses.is_dataclass(value):
            out.update(_leaf_defaults(type(value), f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


#: the controller options that are part of a checkpoint's prior (dotted paths into the env
#: config): the residual was trained on top of the controller with these settings (its gait,
#: stabilizer gains, step adjustment and step timing, ...; only those away from their defaults
#: are carried, but the step adjustment's ``enabled`` always)
_PRIOR_DEFAULTS = _leaf_defaults(ControllerConfig, _CONTROLLER_PREFIX)
PRIOR_FIELDS = tuple(_PRIOR_DEFAULTS)


def _at_path(config: dict[str, Any], path: str) -> tuple[bool, Any]:
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False, None
        node = node[part]
    return True, node


def interface_of(env_config: dict[str, Any] | None) -> dict[str, Any]:
    """The :data:`INTERFACE_FIELDS` and :data:`PRIOR_FIELDS` (by dotted path) of a training env
    config ({} for none: plan-only as registered)."""
    cfg = env_config or {}
    out = {k: cfg[k] for k in INTERFACE_FIELDS if k in cfg}
    for path in PRIOR_FIELDS:
        found, value = _at_path(cfg, path)
        if found and (path == STEP_ADJUST or value != _PRIOR_DEFAULTS[path]):
            out[path] = value
    return out


def uses_step_adjust(interface: dict[str, Any]) -> bool:
    """Whether an agent with this control interface walks with the controller's step adjustment."""
    return bool(interface.get(STEP_ADJUST, False))


def _nested(dotted: dict[str, Any]) -> dict[str, Any]:
    """``{"a.b.c": v}`` → ``{"a": {"b": {"c": v}}}``."""
    out: dict[str, Any] = {}
    for key, value in dotted.items():
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def _baseline_on(prior: dict[str, Any], shared: dict[str, Any]) -> AgentSpec:
    """Plan-only on the controller ``prior`` (dotted controller options beyond ``shared``),
    named by what it sets: ``plan-only+step-adjust`` with the step adjustment on, then the
    options beyond ``enabled`` (step-adjust ones by their own name, others from ``controller.``)."""
    on = bool(prior.get(STEP_ADJUST, shared.get(STEP_ADJUST, False)))
    base = PLAN_ONLY_STEP_ADJUST if on else PLAN_ONLY
    extra = {
        k.removeprefix(_STEP_ADJUST_PREFIX).removeprefix(_CONTROLLER_PREFIX): v
        for k, v in prior.items()
        if k != STEP_ADJUST
    }
    if not extra and on:
        return PLAN_ONLY_STEP_ADJUST
    label = ",".join(f"{k}={v}" for k, v in extra.items())
    config = {**prior, STEP_ADJUST: True} if on else prior
    return AgentSpec(f"{base.name}({label})", env_config=_nested(config))


def baseline_agents(
    interfaces: list[dict[str, Any]],
    shared: dict[str, Any] | None = None,
    step_adjust: bool | None = None,
) -> list[AgentSpec]:
    """The baselines to run beside checkpoints acting through ``interfaces`` (each with the
    ``shared`` env options every agent gets already applied): :data:`PLAN_ONLY`, and if
    ``step_adjust``, plan-only on each distinct controller the checkpoints act on beyond what
    ``shared`` sets for every agent (their prior, :data:`PRIOR_FIELDS`: e.g. the step adjustment
    and its timing, a stabilizer gain), :data:`PLAN_ONLY_STEP_ADJUST` if none does. None: when
    a checkpoint acts on such a controller."""
    shared = shared or {}
    priors: list[dict[str, Any]] = []
    for interface in interfaces:
        mine = {  # in PRIOR_FIELDS order: one name per controller, however it was spelled
            k: interface[k]
            for k in PRIOR_FIELDS
            if k in interface and interface[k] != shared.get(k, _PRIOR_DEFAULTS[k])
        }
        if mine and mine not in priors:
            priors.append(mine)
    if step_adjust is None:
        step_adjust = bool(priors)
    if not step_adjust:
        return [PLAN_ONLY]
    return [PLAN_ONLY, *(_baseline_on(p, shared) for p in priors or [{STEP_ADJUST: True}])]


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
        interfaces.append({**checkpoint_interface(path), **(env_kwargs or {})})
        probe = make_env(EVAL_ENV, interfaces[-1], robot)
        try:
            specs.append(load_agent_spec(path, probe))
        finally:
            probe.close()
    return specs, interfaces


def unique_names(agents: list[AgentSpec]) -> list[AgentSpec]:
    """``agents`` with a repeated name suffixed ``#<index>`` (two runs may share a model stem)."""
    names = [a.name for a in agents]
    return [
        dataclasses.replace(a, name=f"{a.name}#{i}") if names.count(a.name) > 1 else a
        for i, a in enumerate(agents)
    ]


def init_worker() -> None:
    """Initializer of an evaluation worker process: one torch thread, its own models."""
    import torch

    torch.set_num_threads(1)
    clear_cache()


def agent_interface(agent: AgentSpec | None) -> dict[str, Any]:
    """The control interface ``agent`` acts through ({} for plan-only)."""
    return interface_of(agent.env_config if agent is not None else None)


_LOADED: dict[str, tuple[Any, Any]] = {}  # per process: checkpoint path → (model, VecNormalize)


def clear_cache() -> None:
    """Forget the models loaded in this process (each worker loads its own)."""
    _LOADED.clear()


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


# ---------------------------------------------------------------------- episodes
def make_env(env_id: str, overrides: dict[str, Any], robot=None, render_mode=None) -> gym.Env:
    kwargs = {} if robot is None else {"robot": robot}
    return gym.make(
        env_id, render_mode=render_mode, disable_env_checker=True, **kwargs, **overrides
    )


def run_episode(
    spec: AgentSpec,
    env_id: str,
    overrides: dict[str, Any],
    seed: int,
    robot=None,
    frames: list | None = None,
    frame_every: int = 2,
) -> dict[str, Any]:
    """Run one episode in a fresh env; its sums (see :func:`aggregate`). With ``frames`` (a
    list) the env renders in ``rgb_array`` mode every ``frame_every`` steps into it."""
    env = make_env(env_id, overrides, robot, "rgb_array" if frames is not None else None)
    try:
        predict, normalize = agent_policy(spec, env)
        u = env.unwrapped
        cfg, dt = u.config, u.config.control_dt
        obs, _ = env.reset(seed=seed)
        mass_g = float(u.model.body_mass.sum()) * G
        leg = u.robot.leg_dof_adr
        coms, n_steps, term = [], 0, None
        sums = dict.fromkeys(("vel_sq", "com_sq", "zmp_sq", "energy_J", "abs_action"), 0.0)
        counts = dict.fromkeys(("vel", "com", "zmp", "action"), 0)
        delivered = 0.0
        while True:
            x = normalize(obs) if normalize is not None else obs
            action, _ = predict(x, deterministic=True)
            action = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
            obs, _, terminated, truncated, info = env.step(action)
            n_steps += 1
            sums["abs_action"] += float(np.abs(action).sum())
            counts["action"] += action.size
            if frames is not None and (n_steps - 1) % frame_every == 0:
                frames.append(env.render())
            if "com" in info:  # an unstable step reports no measurements
                coms.append(np.asarray(info["com"][:2], dtype=float))
                err = np.asarray(info["velocity_avg"]) - np.asarray(info["command"][:2])
                sums["vel_sq"] += float(err @ err)
                counts["vel"] += 1
                e = coms[-1] - np.asarray(info["com_ref"])
                sums["com_sq"] += float(e @ e)
                counts["com"] += 1
                z = np.asarray(info["zmp"]) - np.asarray(info["zmp_ref"])
                if np.all(np.isfinite(z)):
                    sums["zmp_sq"] += float(z @ z)
                    counts["zmp"] += 1
                delivered = float(info.get("push_impulse_Ns", delivered))
            d = u.data
            power = float(np.abs(d.qfrc_actuator[leg] * d.qvel[leg]).sum())
            if math.isfinite(power):  # not after an unstable step
                sums["energy_J"] += power * dt
            if terminated or truncated:
                term = (info.get("termination") or "terminated") if terminated else None
                break
        stride = 2 * (cfg.controller.gait.single_support + cfg.controller.gait.double_support)
        window = max(1, round(stride / dt))
        dist = path_length(np.array(coms), window) if coms else 0.0
        return {
            "seed": seed,
            "survived": term is None,
            "termination": term,
            "steps": n_steps,
            "time_s": n_steps * dt,
            "distance_m": dist,
            "mass_g_N": mass_g,
            "push_delivered_Ns": delivered,
            **sums,
            **{f"n_{k}": v for k, v in counts.items()},
        }
    finally:
        env.close()


def versions() -> dict[str, str]:
    import gymnasium
    import mujoco
    import stable_baselines3
    import torch

    return {
        "python": platform.python_version(),
        "lipgym": lipgym.__version__,
        "numpy": np.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }


# ---------------------------------------------------------------------- output
