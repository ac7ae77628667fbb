"""Evaluation scenarios and suites: env overrides, commands, seeds, push sweeps."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipgym.envs.config import WalkEnvConfig

EVAL_ENV = "lipgym/G1Walk-v0"
SUITES = ("flat", "speed", "push", "mismatch", "rough")
SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)  # m/s, the speed suite
PUSH_SPEED = 0.25  # m/s forward in the push scenarios
PUSH_LEVELS = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0)  # N·s
PUSH_STEP = 4  # the pushed step (1 = the first swing): its single support is 3.2–3.8 s
PUSH_PHASE = 0.3  # push start, fraction of that single support
SURVIVE_AFTER = 3.0  # s after the push start; the episode ends then (so one push only)
PUSH_DIRECTIONS = {
    "push-sagittal": (("forward", 0.0), ("backward", math.pi)),
    "push-lateral": (("left", math.pi / 2), ("right", -math.pi / 2)),
}
G = 9.81
METRICS = (
    "survival_rate",
    "distance_m",
    "speed_mps",
    "vel_rms_mps",
    "com_rms_m",
    "zmp_rms_m",
    "push_impulse_50_Ns",
    "cost_of_transport",
    "mean_abs_residual",
    "mean_episode_steps",
)


@dataclass(frozen=True)
class Scenario:
    """One evaluation scenario.

    Attributes:
        name: e.g. ``"speed-0.3"``.
        env_id: the Gymnasium id.
        overrides: config overrides (flat names, see :func:`lipgym.envs.make_config`).
        levels: push impulses (N·s) swept, each with ``episodes`` episodes; None: no sweep.
        directions: ``(label, angle)`` push directions; episode ``i`` uses ``i mod len``.
        optional: an env error for it (NotImplementedError/ValueError) skips it, not the run.
    """

    name: str
    env_id: str = EVAL_ENV
    overrides: dict[str, Any] = field(default_factory=dict)
    levels: tuple[float, ...] | None = None
    directions: tuple[tuple[str, float], ...] | None = None
    optional: bool = False

    def episode_overrides(self, level: int | None, index: int) -> dict[str, Any]:
        """The overrides of one episode: the scenario's plus its push impulse and direction."""
        out = dict(self.overrides)
        if self.levels is not None and level is not None:
            j = self.levels[level]
            _, angle = self.directions[index % len(self.directions)]
            out.update(push_impulse_range=(j, j), push_angle_range=(angle, angle))
        return out

    def describe(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def push_time(cfg: WalkEnvConfig, physics_dt: float, push_step: int = PUSH_STEP) -> float:
    """Start (plan time, s) of the push: ``PUSH_PHASE`` into step ``push_step``'s single support,
    half a physics step before a physics step (on the grid itself rounding drops a substep)."""
    if isinstance(push_step, bool) or not isinstance(push_step, int) or push_step < 1:
        raise ValueError(f"push_step must be an integer >= 1 (1: the first swing), got {push_step}")
    gait = cfg.controller.gait
    t_lift = gait.start_duration + (push_step - 1) * (gait.single_support + gait.double_support)
    t = t_lift + PUSH_PHASE * gait.single_support
    return round(round(t / physics_dt) * physics_dt - 0.5 * physics_dt, 6)


def build_suite(
    suite: str,
    base: WalkEnvConfig,
    torso_mass: float,
    friction: float,
    physics_dt: float,
    push_step: int = PUSH_STEP,
) -> list[Scenario]:
    """The scenarios of ``suite`` (or of every suite for ``"all"``).

    Args:
        base: the evaluation's env config before scenario overrides (sets the push timing).
        torso_mass: nominal torso mass (kg): the mismatch adds 20 % of it.
        friction: nominal floor friction, the pinned value in the other mismatch scenarios.
        physics_dt: the model's physics step (s).
        push_step: the pushed step of the push suite (a gait with shorter steps than the
            registered one may need a later one, see the error).
    """
    if suite == "all":
        return [
            s
            for name in SUITES
            for s in build_suite(name, base, torso_mass, friction, physics_dt, push_step)
        ]
    if suite == "flat":
        return [Scenario("flat")]
    if suite == "speed":
        return [
            Scenario(
                f"speed-{v:g}",
                overrides={
                    "vx_range": (v, v),
                    "vy_range": (0.0, 0.0),
                    "yaw_rate_range": (0.0, 0.0),
                },
            )
            for v in SPEEDS
        ]
    if suite == "push":
        t = push_time(base, physics_dt, push_step)
        steps = math.ceil(round((t + SURVIVE_AFTER) / base.control_dt, 6))
        if not t + SURVIVE_AFTER < 2 * t + 0.1:  # the env pushes again push_interval after
            raise ValueError(
                f"push_step {push_step} pushes at {t:.2f} s, before {SURVIVE_AFTER - 0.1:.1f} s: "
                "a second push would fall inside the episode; push a later step"
            )
        common = {
            "vx_range": (PUSH_SPEED, PUSH_SPEED),
            "vy_range": (0.0, 0.0),
            "yaw_rate_range": (0.0, 0.0),
            "push": True,
            "push_interval_range": (t, t),
            "max_episode_steps": steps,
        }
        return [
            Scenario(name, overrides=common, levels=PUSH_LEVELS, directions=dirs)
            for name, dirs in PUSH_DIRECTIONS.items()
        ]
    if suite == "mismatch":
        nominal = {
            "randomize": True,
            "friction_range": (friction, friction),
            "mass_scale_range": (1.0, 1.0),
            "torso_mass_offset_range": (0.0, 0.0),
            "kp_scale_range": (1.0, 1.0),
        }
        m = 0.2 * torso_mass
        return [
            Scenario(
                "mismatch-torso+20%", overrides={**nominal, "torso_mass_offset_range": (m, m)}
            ),
            Scenario("mismatch-friction-0.4", overrides={**nominal, "friction_range": (0.4, 0.4)}),
            Scenario("mismatch-kp-20%", overrides={**nominal, "kp_scale_range": (0.8, 0.8)}),
        ]
    if suite == "rough":
        return [Scenario("rough", overrides={"terrain": "rough"}, optional=True)]
    raise ValueError(f"unknown suite {suite!r}; known: {[*SUITES, 'all']}")


def push_scenario(name: str, base: WalkEnvConfig, robot, push_step: int = PUSH_STEP) -> Scenario:
    """The push suite's scenario ``name`` (a key of :data:`PUSH_DIRECTIONS`) for the env config
    ``base``, on ``robot``'s model (a :class:`lipgym.robots.RobotModel`)."""
    if name not in PUSH_DIRECTIONS:
        raise ValueError(f"scenario must be one of {sorted(PUSH_DIRECTIONS)}, got {name!r}")
    model = robot.model
    (scenario,) = [
        s
        for s in build_suite(
            "push",
            base,
            torso_mass=float(model.body_mass[model.body("torso_link").id]),
            friction=float(model.geom_friction[robot.floor_geom_id, 0]),
            physics_dt=float(model.opt.timestep),
            push_step=push_step,
        )
        if s.name == name
    ]
    return scenario


def episode_seed(seed: int, index: int) -> int:
    """The env seed of episode ``index``: the same for every agent, scenario and level."""
    return int(np.random.SeedSequence([int(seed), int(index)]).generate_state(1)[0])


# ---------------------------------------------------------------------- config comparison
