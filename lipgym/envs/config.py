"""Configuration of the walking environments: every option is a field of a frozen dataclass.

``gym.make("lipgym/G1Walk-v0", **overrides)`` sets any field of :class:`WalkEnvConfig` (nested
ones by their own dataclass or, flat, as ``push_impulse_range=...`` etc.); a wrong name or an
out-of-range value raises ``ValueError`` naming it.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from typing import Any

from lipgym.control import DEFAULT_PRESET, ControllerConfig, controller_preset
from lipgym.envs.command import COMMAND_LIMITS
from lipgym.errors import ConfigError
from lipgym.gait.cadence import check_range_plannable

__all__ = [
    "ACTIONS",
    "ACTION_SIZES",
    "MAX_LATENCY",
    "PerturbationConfig",
    "RewardWeights",
    "WalkEnvConfig",
    "make_config",
]


ACTIONS = ("joint", "plan", "hybrid")
ACTION_SIZES = {"joint": 12, "plan": 4, "hybrid": 16}  # action dimension of each action space
MAX_LATENCY = 3  # control ticks: the most actuator latency PerturbationConfig.latency takes


def _range(name: str, value: tuple[float, float], lo: float, hi: float) -> None:
    try:
        a, b = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a (min, max) pair of numbers, got {value!r}") from None
    if not (math.isfinite(a) and math.isfinite(b) and lo <= a <= b <= hi):
        raise ConfigError(
            f"{name} must be a (min, max) pair with {lo} <= min <= max <= {hi}, got {value}"
        )


def _in(name: str, value: float, lo: float, hi: float) -> None:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ConfigError(f"{name} must be a number in [{lo}, {hi}], got {value!r}")
    if not (math.isfinite(value) and lo <= value <= hi):
        raise ConfigError(f"{name} must be in [{lo}, {hi}], got {value}")


def _bool(name: str, value: object) -> None:
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be True or False, got {value!r}")


def _latency(value: object) -> int:
    """``latency`` as an int number of control ticks (``True``/``False``: 1/0)."""
    if isinstance(value, bool):
        return int(value)
    if not isinstance(value, numbers.Integral) or not 0 <= value <= MAX_LATENCY:
        raise ConfigError(
            f"latency must be an integer number of control ticks in [0, {MAX_LATENCY}] "
            f"(True/False: 1/0), got {value!r}"
        )
    return int(value)


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the reward terms (see :mod:`lipgym.envs.reward` for each term's definition).

    Tracking terms are ``exp(−(error/scale)²)`` in [0, 1]; penalties are ≥ 0 and subtracted.
    """

    com_tracking: float = 1.0
    dcm_tracking: float = 0.5
    zmp_tracking: float = 0.25
    foot_placement: float = 0.5
    velocity_tracking: float = 1.0
    upright: float = 0.5
    alive: float = 1.0
    action_magnitude: float = 0.2
    action_rate: float = 0.1
    torque: float = 0.05
    # error scales of the tracking terms (m, m, m, m, m/s, rad)
    com_scale: float = 0.03
    dcm_scale: float = 0.05
    zmp_scale: float = 0.05
    foot_scale: float = 0.05
    velocity_scale: float = 0.15
    upright_scale: float = 0.1

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real):
                raise ConfigError(f"reward {f.name} must be a number, got {v!r}")
            if f.name.endswith("_scale"):
                if not (math.isfinite(v) and v > 0):
                    raise ConfigError(f"reward {f.name} must be finite and > 0, got {v}")
            elif not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"reward weight {f.name} must be finite and >= 0, got {v}")


@dataclass(frozen=True)
class PerturbationConfig:
    """Pushes and domain randomization (all off by default; on in ``G1WalkPush-v0``).

    Attributes:
        push: random pushes at the pelvis.
        push_probability: chance that an episode has pushes at all (drawn at reset; 1: every
            episode, the others walk undisturbed, e.g. to train for both).
        push_impulse_range: impulse magnitude (N·s).
        push_angle_range: direction in the heading frame (rad; 0 = forward, π/2 = left).
        push_interval_range: time between pushes (s).
        push_duration: the push is a constant force over this window (s).
        friction_range: floor sliding friction, sampled per episode.
        mass_scale_range: every link's mass scaled by one factor each (±10 % by default when on).
        torso_mass_offset_range: extra mass on the torso (kg).
        kp_scale_range: scale of the leg position gains (and of the damping with them).
        latency: actuator latency in controller ticks, 0 to :data:`MAX_LATENCY` (0: none): the
            ctrl applied at tick ``k`` is the one computed at tick ``max(0, k − latency)`` (the
            first ticks of an episode apply its first ctrl). ``True``/``False`` (configs stored
            before it counted ticks) are read as 1/0; the field holds the int.
        terrain: ``"flat"`` or ``"rough"``: a heightfield floor of smooth random bumps, new every
            episode, flat around the start (:class:`lipgym.envs.perturbations.RoughTerrain`).
        rough_amplitude: peak height of the rough heightfield (m), bumps in ±amplitude.
        randomize: master switch of the per-episode randomization above.
    """

    push: bool = False
    push_probability: float = 1.0
    push_impulse_range: tuple[float, float] = (2.0, 8.0)
    push_angle_range: tuple[float, float] = (-math.pi, math.pi)
    push_interval_range: tuple[float, float] = (3.0, 6.0)
    push_duration: float = 0.1
    randomize: bool = False
    friction_range: tuple[float, float] = (0.5, 1.0)
    mass_scale_range: tuple[float, float] = (0.9, 1.1)
    torso_mass_offset_range: tuple[float, float] = (-1.0, 2.0)
    kp_scale_range: tuple[float, float] = (0.9, 1.1)
    latency: int = 0
    terrain: str = "flat"
    rough_amplitude: float = 0.02

    def __post_init__(self) -> None:
        for name in ("push", "randomize"):
            _bool(name, getattr(self, name))
        object.__setattr__(self, "latency", _latency(self.latency))
        _in("push_probability", self.push_probability, 0.0, 1.0)
        _range("push_impulse_range", self.push_impulse_range, 0.0, 100.0)
        _range("push_angle_range", self.push_angle_range, -2 * math.pi, 2 * math.pi)
        _range("push_interval_range", self.push_interval_range, 0.1, 1000.0)
        _in("push_duration", self.push_duration, 0.002, 1.0)
        _range("friction_range", self.friction_range, 0.05, 3.0)
        _range("mass_scale_range", self.mass_scale_range, 0.5, 2.0)
        _range("torso_mass_offset_range", self.torso_mass_offset_range, -5.0, 20.0)
        _range("kp_scale_range", self.kp_scale_range, 0.3, 3.0)
        _in("rough_amplitude", self.rough_amplitude, 0.0, 0.1)
        if self.terrain not in ("flat", "rough"):
            raise ConfigError(f"terrain must be 'flat' or 'rough', got {self.terrain!r}")


@dataclass(frozen=True)
class WalkEnvConfig:
    """The walking environment.

    Attributes:
        prior: ``"plan"`` (residual on the analytical controller) or ``"none"`` (the action is
            the joint target around the nominal pose; the plan still feeds observation/reward).
        action: ``"joint"`` (12 leg joint offsets), ``"plan"`` (ZMP and next-footstep offsets)
            or ``"hybrid"`` (both: the 12 joint offsets, then the 4 plan-space offsets).
        residual_scale: joint offset per unit action (rad), all 12 leg joints.
        none_action_scale: joint target range per unit action for ``prior="none"`` (rad).
        plan_zmp_scale: ZMP offset per unit action for ``action="plan"``/``"hybrid"`` (m).
        plan_step_scale: next-footstep offset per unit action for ``"plan"``/``"hybrid"`` (m).
        vx_range, vy_range, yaw_rate_range: command sampled per episode (m/s, m/s, rad/s).
        control_dt: environment step (s), 50 Hz by default.
        max_episode_steps: truncation length. (``gym.make(id, max_episode_steps=N)`` does not set
            it: Gymnasium takes that argument for its own ``TimeLimit`` wrapper, which truncates
            at ``N``; set the field with ``config=WalkEnvConfig(max_episode_steps=N)``.)
        obs_noise: standard deviation scale of the observation noise (0: none).
        min_pelvis_height: terminate below this (m).
        max_tilt: terminate when the pelvis tilts more than this (rad).
        settle_time: standing time before walking starts at reset (s).
        init_noise: joint angle/velocity noise at reset (rad, rad/s).
        reward: reward weights.
        perturbation: pushes and randomization.
        controller: the analytical controller (prior, observation and reward reference), or
            the name of a preset (:data:`lipgym.control.CONTROLLER_PRESETS`: ``"classic"``,
            ``"cross-over"``, ``"step-timing-dcm4"``, ...), replaced by its config.
            Default: the registered preset (:data:`lipgym.control.DEFAULT_PRESET`,
            ``"cadence"``); :class:`ControllerConfig`'s own defaults are ``"classic"``.
    """

    prior: str = "plan"
    action: str = "joint"
    residual_scale: float = 0.1
    none_action_scale: float = 0.5
    plan_zmp_scale: float = 0.02
    plan_step_scale: float = 0.05
    vx_range: tuple[float, float] = (0.1, 0.3)
    vy_range: tuple[float, float] = (-0.05, 0.05)
    yaw_rate_range: tuple[float, float] = (-0.1, 0.1)
    control_dt: float = 0.02
    max_episode_steps: int = 1000
    obs_noise: float = 0.0
    min_pelvis_height: float = 0.45
    max_tilt: float = 0.7
    settle_time: float = 0.3
    init_noise: float = 0.01
    reward: RewardWeights = field(default_factory=RewardWeights)
    perturbation: PerturbationConfig = field(default_factory=PerturbationConfig)
    controller: ControllerConfig = field(default_factory=lambda: controller_preset(DEFAULT_PRESET))

    def __post_init__(self) -> None:
        if isinstance(self.controller, str):  # a preset's name
            object.__setattr__(self, "controller", controller_preset(self.controller))
        for name, kind in (
            ("reward", RewardWeights),
            ("perturbation", PerturbationConfig),
            ("controller", ControllerConfig),
        ):
            if not isinstance(getattr(self, name), kind):
                raise ConfigError(f"{name} must be a {kind.__name__}, got {getattr(self, name)!r}")
        if self.prior not in ("plan", "none"):
            raise ConfigError(f"prior must be 'plan' or 'none', got {self.prior!r}")
        if self.action not in ACTIONS:
            raise ConfigError(f"action must be one of {ACTIONS}, got {self.action!r}")
        if self.prior == "none" and self.action != "joint":
            raise ConfigError(f"action={self.action!r} needs prior='plan'")
        _in("residual_scale", self.residual_scale, 0.0, 1.0)
        _in("none_action_scale", self.none_action_scale, 0.0, 3.0)
        _in("plan_zmp_scale", self.plan_zmp_scale, 0.0, 0.2)
        _in("plan_step_scale", self.plan_step_scale, 0.0, 0.3)
        for key, (lo, hi) in COMMAND_LIMITS.items():  # what the env accepts
            _range(f"{key}_range", getattr(self, f"{key}_range"), lo, hi)
        # ... and what its controller can plan (the box's corners are the hardest commands)
        check_range_plannable(
            self.vx_range,
            self.vy_range,
            self.yaw_rate_range,
            self.controller.gait,
            f"vx_range {self.vx_range}, vy_range {self.vy_range}, "
            f"yaw_rate_range {self.yaw_rate_range}",
        )
        _in("control_dt", self.control_dt, 0.002, 0.1)
        ratio = self.control_dt / self.controller.control_dt
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ConfigError(
                f"control_dt ({self.control_dt}) must be a multiple of the controller's "
                f"control_dt ({self.controller.control_dt})"
            )
        if not (
            isinstance(self.max_episode_steps, int)
            and not isinstance(self.max_episode_steps, bool)
            and self.max_episode_steps >= 1
        ):
            raise ConfigError(
                f"max_episode_steps must be an int >= 1, got {self.max_episode_steps}"
            )
        _in("obs_noise", self.obs_noise, 0.0, 10.0)
        _in("min_pelvis_height", self.min_pelvis_height, 0.0, 1.0)
        _in("max_tilt", self.max_tilt, 0.05, math.pi)
        _in("settle_time", self.settle_time, 0.0, 5.0)
        _in("init_noise", self.init_noise, 0.0, 0.5)


def make_config(base: WalkEnvConfig | None = None, **overrides: Any) -> WalkEnvConfig:
    """``base`` with ``overrides``: top-level fields, or fields of ``reward``/``perturbation``
    given flat (``push=True``, ``alive=2.0``); any nested field (also of the analytical
    controller) by its dotted path (``"reward.alive"``, ``"controller.step_adjust.enabled"``,
    ``"controller.gait.single_support"``); ``controller="step-timing-dcm4"`` (a preset's name,
    :mod:`lipgym.control.presets`) first, dotted controller options on top of it."""
    base = WalkEnvConfig() if base is None else base
    if isinstance(overrides.get("controller"), str):  # the preset, before any dotted option
        base = dataclasses.replace(base, controller=controller_preset(overrides.pop("controller")))
    top = {f.name for f in dataclasses.fields(WalkEnvConfig)}
    nested = {
        "reward": {f.name for f in dataclasses.fields(RewardWeights)},
        "perturbation": {f.name for f in dataclasses.fields(PerturbationConfig)},
    }
    direct: dict[str, Any] = {}
    sub: dict[str, dict[str, Any]] = {"reward": {}, "perturbation": {}}
    for key, value in overrides.items():
        if "." in key:
            group, *path = key.split(".")
            if group not in top:
                raise ConfigError(f"unknown option {key!r}; valid groups: {sorted(top)}")
            current = direct.get(group, getattr(base, group))
            direct[group] = _replace_path(current, path, value, key)
        elif key in top:
            direct[key] = value
        elif any(key in names for names in nested.values()):
            group = next(g for g, names in nested.items() if key in names)
            sub[group][key] = value
        else:
            valid = sorted(top | nested["reward"] | nested["perturbation"])
            raise ConfigError(f"unknown option {key!r}; valid: {valid}")
    for group in ("reward", "perturbation"):
        if sub[group]:
            current = direct.get(group, getattr(base, group))
            direct[group] = dataclasses.replace(current, **_tuples(sub[group]))
    return dataclasses.replace(base, **_tuples(direct))


def _replace_path(obj: Any, path: list[str], value: Any, key: str) -> Any:
    """``obj`` (a frozen dataclass) with the field at ``path`` set to ``value``; each level is
    rebuilt, so its own checks run. ``key`` (the dotted option) names any error."""
    if not dataclasses.is_dataclass(obj):
        raise ConfigError(f"unknown option {key!r}: {type(obj).__name__} has no fields")
    names = sorted(f.name for f in dataclasses.fields(obj))
    name = path[0]
    if name not in names:
        raise ConfigError(
            f"unknown option {key!r}: {type(obj).__name__} has no field {name!r}; valid: {names}"
        )
    if len(path) == 1:
        new = _tuples({name: value})[name]
    else:
        new = _replace_path(getattr(obj, name), path[1:], value, key)
    return dataclasses.replace(obj, **{name: new})


def _tuples(d: dict[str, Any]) -> dict[str, Any]:
    """Lists from JSON/CLI become tuples (the dataclasses are frozen and hashable)."""
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}
