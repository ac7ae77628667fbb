"""Evaluation scenarios and suites: env overrides, commands, seeds, push sweeps.

The push benchmark (suite ``push``, scenario ``push``): walking at :data:`PUSH_SPEED` forward,
one 0.1 s push at the pelvis per episode, its start drawn uniformly over one full stride after
the start ramp (the stride from the lift-off of :func:`default_push_step`, the 4th step on the
registered gait: single and double support, either foot) and its direction uniformly on the
circle (heading frame; both stratified, :func:`push_draws`); the episode ends
:data:`SURVIVE_AFTER` s after the push start. The draws of episode ``i`` (the phase of the
stride, the direction, and the env seed ``episode_seed(seed, i)``) are the same for every agent
and impulse level: paired; each agent is pushed at that phase of its own gait
(:class:`PushTiming`).
The impulse levels step by :data:`PUSH_LEVEL_STEP` from it and are extended for each agent until
its survival is 0 at two consecutive levels (:func:`sweep_done`), up to :data:`PUSH_MAX_IMPULSE`.
The suite ``push-fixed-phase`` keeps the one-instant sweeps (``push-sagittal``,
``push-lateral``: 30 % into that step's single support, fixed levels, two directions each).

The suites of ``all`` (:data:`ALL_SUITES`) are the standard set, within the analytical
controller's measured envelope. The suite ``envelope`` (not in ``all``) holds the commands and
perturbations past it, on the same seeds, episode counts and paired draws:

- ``speed-0.7`` … ``speed-1`` (:data:`ENVELOPE_SPEEDS`, straight, :data:`ENVELOPE_EPISODE_STEPS`
  steps = 30 s), ``sideways-0.3`` (:data:`ENVELOPE_SIDEWAYS`) and ``turning-1``
  (:data:`ENVELOPE_TURNING`); optional: an env that rejects the command (its
  ``COMMAND_LIMITS``) skips them, and a controller that cannot plan it
  (:class:`lipgym.gait.cadence.UnplannableCommand`) has it reported as not plannable for that
  agent alone (:mod:`agents.evaluation.runner`);
- ``rough-3cm-0.3`` and ``rough-3cm-0.5``: rough terrain of :data:`ENVELOPE_ROUGH_AMPLITUDE`
  at :data:`ENVELOPE_ROUGH_SPEEDS` straight (optional, as ``rough``);
- ``push-0.5``: the push benchmark at :data:`ENVELOPE_PUSH_SPEED` forward (its draws, levels
  and timing as ``push``'s; a swept scenario like it);
- ``mismatch-kp-60%``, ``mismatch-friction-0.2``, ``mismatch-latency-2`` (two control ticks of
  actuator latency): on the nominal randomization of the standard mismatch scenarios, pooled
  into their own figure (:data:`ENVELOPE_MISMATCH_POOL`), apart from the standard one's
  (:data:`MISMATCH_POOL`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lipgym.envs.config import WalkEnvConfig

EVAL_ENV = "lipgym/G1Walk-v0"
SUITES = ("flat", "speed", "push", "mismatch", "rough", "push-fixed-phase", "envelope")
#: the suites of ``--suite all``: the standard set (``push-fixed-phase`` and ``envelope`` are not)
ALL_SUITES = ("flat", "speed", "push", "mismatch", "rough")
SPEEDS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6)  # m/s, the speed suite
#: the envelope suite: forward speeds (m/s, straight) past the analytical controller's envelope
ENVELOPE_SPEEDS = (0.7, 0.8, 0.9, 1.0)
ENVELOPE_EPISODE_STEPS = 1500  # env steps of the envelope speed scenarios (30 s at 50 Hz)
ENVELOPE_SIDEWAYS = 0.3  # m/s to the left, the envelope's ``sideways-0.3``
ENVELOPE_TURNING = 1.0  # rad/s in place, the envelope's ``turning-1``
ENVELOPE_ROUGH_AMPLITUDE = 0.03  # m: the envelope's rough terrain
ENVELOPE_ROUGH_SPEEDS = (0.3, 0.5)  # m/s forward on it
ENVELOPE_PUSH_SPEED = 0.5  # m/s forward in the envelope's push benchmark ``push-0.5``
ENVELOPE_KP_SCALE = 0.4  # leg PD gains −60 %
ENVELOPE_FRICTION = 0.2  # floor friction
ENVELOPE_LATENCY = 2  # control ticks of actuator latency
#: the envelope's mismatch scenarios (kp, friction, latency), in :data:`ENVELOPE_MISMATCH_POOL`
ENVELOPE_MISMATCH = (
    f"mismatch-kp-{100 * (1 - ENVELOPE_KP_SCALE):.0f}%",
    f"mismatch-friction-{ENVELOPE_FRICTION:g}",
    f"mismatch-latency-{ENVELOPE_LATENCY}",
)
#: the pooled survival figures the mismatch scenarios count into (:attr:`Scenario.pool`)
MISMATCH_POOL = "mismatch (pooled)"
ENVELOPE_MISMATCH_POOL = "envelope mismatch (pooled)"
PUSH_SPEED = 0.25  # m/s forward in the push scenarios
PUSH_LEVELS = (2.0, 4.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0)  # N·s
PUSH_STEP = 4  # the earliest pushed step (1 = the first swing): 3.2–3.8 s single support
# on the registered gait; a gait with shorter steps pushes the first later step that leaves the
# episode's second push outside it (default_push_step)
PUSH_PHASE = 0.3  # push start, fraction of that single support
SURVIVE_AFTER = 3.0  # s after the push start; the episode ends then (so one push only)
# the env pushes again one push interval after the first: a pushed step lifting off before this
# (plan time, s) would see that second push inside its episode
_EARLIEST_LIFT_OFF = SURVIVE_AFTER - 0.1
PUSH_LEVEL_STEP = 2.0  # N·s between the push benchmark's levels (its first level too)
PUSH_MAX_IMPULSE = 60.0  # N·s: the push benchmark's sweep stops here at the latest
PUSH_EPISODES = 24  # episodes per level of the push benchmark (draws of phase and direction)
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
class PushTiming:
    """When a push scenario's push starts, in the gait of the episode's own controller: agents
    on different gaits are pushed at the same phase of their own steps (paired by phase).

    Attributes:
        physics_dt: the model's physics step (s); a start lies half of one before a physics
            step (:func:`_on_grid`).
        step: the pushed step (1: the first swing), or the first step of the pushed stride (the
            push benchmark); None: :func:`default_push_step` of the episode's config.
        phase: the fixed-phase push's start, a fraction of that step's single support.
    """

    physics_dt: float
    step: int | None = None
    phase: float = PUSH_PHASE

    def start(self, cfg: WalkEnvConfig, stride_phase: float | None = None) -> float:
        """The push start (s, plan time) in the gait of ``cfg``: ``phase`` into the pushed
        step's single support, or with ``stride_phase`` (the push benchmark's draw, in [0, 1))
        that fraction of the stride (two steps) from its lift-off."""
        t0 = _lift_off(cfg, self.step)
        gait = cfg.controller.gait
        if stride_phase is None:
            return _on_grid(t0 + self.phase * gait.single_support, self.physics_dt)
        return _on_grid(t0 + 2.0 * gait.step_duration * stride_phase, self.physics_dt)

    def overrides(self, cfg: WalkEnvConfig, stride_phase: float | None = None) -> dict[str, Any]:
        """The env overrides of one push in the gait of ``cfg``: its start, and the episode's end
        :data:`SURVIVE_AFTER` s later."""
        t = self.start(cfg, stride_phase)
        steps = math.ceil(round((t + SURVIVE_AFTER) / cfg.control_dt, 6))
        return {"push_interval_range": (t, t), "max_episode_steps": steps}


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
        draws: the push benchmark's episodes, ``(push start (fraction of the pushed stride, in
            [0, 1)), direction (rad, heading frame))`` of episode ``i``; its levels are swept
            for each agent until :func:`sweep_done`. None: pushes (if any) as ``overrides``,
            ``timing`` and ``directions`` say.
        timing: when the push starts, in each agent's own gait (None: no timed push).
        pool: the pooled survival figure it counts into (:data:`MISMATCH_POOL`,
            :data:`ENVELOPE_MISMATCH_POOL`); None: none.
    """

    name: str
    env_id: str = EVAL_ENV
    overrides: dict[str, Any] = field(default_factory=dict)
    levels: tuple[float, ...] | None = None
    directions: tuple[tuple[str, float], ...] | None = None
    optional: bool = False
    draws: tuple[tuple[float, float], ...] | None = None
    timing: PushTiming | None = None
    pool: str | None = None

    def episode_overrides(
        self, level: int | None, index: int, cfg: WalkEnvConfig | None = None
    ) -> dict[str, Any]:
        """The overrides of one episode in the env config ``cfg`` (the agent's, before the
        scenario's: its gait times the push): the scenario's, the push start and the episode
        length, the push impulse and direction."""
        out = dict(self.overrides)
        if self.timing is not None:
            if cfg is None:
                raise ValueError(
                    f"scenario {self.name!r} times its push in the agent's gait: pass its cfg"
                )
            phase = None if self.draws is None else self.draws[index % len(self.draws)][0]
            out.update(self.timing.overrides(cfg, phase))
        if self.levels is None or level is None:
            return out
        j = self.levels[level]
        if self.draws is not None:
            _, angle = self.draws[index % len(self.draws)]
        else:
            _, angle = self.directions[index % len(self.directions)]
        out.update(push_impulse_range=(j, j), push_angle_range=(angle, angle))
        return out

    @property
    def swept(self) -> bool:
        """Whether its levels are extended per agent (the push benchmark: ``push``,
        ``push-0.5``)."""
        return self.draws is not None

    def describe(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


def default_push_step(cfg: WalkEnvConfig) -> int:
    """The pushed step of both push suites: the first from :data:`PUSH_STEP` on that lifts off
    later than ``SURVIVE_AFTER − 0.1`` s (the env pushes again one push interval after the
    first, so an earlier push would see a second one inside its episode)."""
    k = PUSH_STEP
    while cfg.controller.gait.lift_off(k) <= _EARLIEST_LIFT_OFF:
        k += 1
    return k


def _lift_off(cfg: WalkEnvConfig, push_step: int | None) -> float:
    """Lift-off (plan time, s) of step ``push_step`` (1: the first swing; None: the default);
    :class:`ValueError` where a push from it would see the env's second push in its episode."""
    if push_step is None:
        push_step = default_push_step(cfg)
    if isinstance(push_step, bool) or not isinstance(push_step, int) or push_step < 1:
        raise ValueError(f"push_step must be an integer >= 1 (1: the first swing), got {push_step}")
    t0 = cfg.controller.gait.lift_off(push_step)
    if t0 <= _EARLIEST_LIFT_OFF:
        raise ValueError(
            f"push_step {push_step} lifts off at {t0:.2f} s, before {_EARLIEST_LIFT_OFF:.1f} "
            "s: a second push would fall inside the episode; push a later step"
        )
    return t0


def _on_grid(t: float, physics_dt: float) -> float:
    """``t`` moved to half a physics step before a physics step (on the grid itself, rounding
    would drop a substep of the push)."""
    return round(round(t / physics_dt) * physics_dt - 0.5 * physics_dt, 6)


def push_time(cfg: WalkEnvConfig, physics_dt: float, push_step: int | None = None) -> float:
    """Start (plan time, s) of the fixed-phase push in the gait of ``cfg``: ``PUSH_PHASE`` into
    step ``push_step``'s single support, on the physics grid (:func:`_on_grid`)."""
    return PushTiming(physics_dt, push_step).start(cfg)


def push_draws(episodes: int, seed: int) -> tuple[tuple[float, float], ...]:
    """The push benchmark's draws: for episode ``i``, ``(stride phase, direction)``.

    The phase is uniform in [0, 1): the push starts that fraction of the stride (two steps)
    after the pushed stride's lift-off, in each agent's own gait (:class:`PushTiming`); the
    direction is uniform on the circle (rad, heading frame, in [−π, π)). Both are stratified, so
    that few episodes still cover the stride and every direction evenly: episode ``i`` pushes in
    the 90° sector ``i mod 4`` (forward, left, backward, right: uniform inside it), and the
    phases fall one in each of ``episodes`` equal parts of the stride, in an order shuffled
    independently of the sectors. From ``SeedSequence([seed, 1])``: the same for every agent
    and level.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 1]))
    part = rng.permutation(episodes)  # which part of the stride each episode's start is in
    phase = (part + rng.uniform(size=episodes)) / episodes
    offset = rng.uniform(-math.pi / 4, math.pi / 4, size=episodes)
    out = []
    for i in range(episodes):
        a = (i % 4) * math.pi / 2 + float(offset[i])  # sectors at 0, π/2, π, 3π/2
        out.append((float(phase[i]), math.atan2(math.sin(a), math.cos(a))))
    return tuple(out)


def sweep_done(survival: list[float]) -> bool:
    """Whether a push benchmark sweep may stop: survival 0 at the last two levels run."""
    return len(survival) >= 2 and survival[-1] == 0.0 and survival[-2] == 0.0


def build_suite(
    suite: str,
    base: WalkEnvConfig,
    torso_mass: float,
    friction: float,
    physics_dt: float,
    push_step: int | None = None,
    push_episodes: int = PUSH_EPISODES,
    seed: int = 0,
    push_speed: float = PUSH_SPEED,
    push_level_step: float = PUSH_LEVEL_STEP,
) -> list[Scenario]:
    """The scenarios of ``suite`` (or of every suite of :data:`ALL_SUITES` for ``"all"``).

    Args:
        base: the evaluation's env config before scenario overrides: the push timing is
            checked on its gait (each agent's own gait times its pushes, :class:`PushTiming`).
        torso_mass: nominal torso mass (kg): the mismatch adds 20 % of it.
        friction: nominal floor friction, the pinned value in the other mismatch scenarios.
        physics_dt: the model's physics step (s).
        push_step: the pushed step (the fixed-phase suite) or the first step of the pushed
            stride (the push benchmarks); None: :func:`default_push_step`.
        push_episodes: the push benchmarks' draws (episodes per level).
        seed: the evaluation's base seed (the push benchmarks' draws).
        push_speed: the forward command of both push suites (m/s); the envelope's ``push-0.5``
            walks at :data:`ENVELOPE_PUSH_SPEED` whatever it is.
        push_level_step: the push benchmarks' level spacing, and their first level (N·s).
    """
    kw = dict(
        push_step=push_step,
        push_episodes=push_episodes,
        seed=seed,
        push_speed=push_speed,
        push_level_step=push_level_step,
    )
    if suite == "all":
        return [
            s
            for name in ALL_SUITES
            for s in build_suite(name, base, torso_mass, friction, physics_dt, **kw)
        ]
    straight = {"vy_range": (0.0, 0.0), "yaw_rate_range": (0.0, 0.0)}
    if suite == "flat":
        return [Scenario("flat")]
    if suite == "speed":
        return [
            Scenario(f"speed-{v:g}", overrides={"vx_range": (v, v), **straight}) for v in SPEEDS
        ]
    timing = PushTiming(physics_dt, push_step)

    def benchmark(name: str, speed: float) -> Scenario:
        """The push benchmark (swept) at ``speed`` forward."""
        if not (math.isfinite(push_level_step) and 0.1 <= push_level_step <= 20.0):
            raise ValueError(f"push_level_step must be in [0.1, 20] N·s, got {push_level_step}")
        if (
            isinstance(push_episodes, bool)
            or not isinstance(push_episodes, int)
            or push_episodes < 1
        ):
            raise ValueError(f"push_episodes must be an integer >= 1, got {push_episodes}")
        n = math.floor(round(PUSH_MAX_IMPULSE / push_level_step, 6))
        levels = tuple(round(push_level_step * (k + 1), 6) for k in range(n))
        timing.start(base, 0.0)  # a bad push_step fails here, not in an episode
        draws = push_draws(push_episodes, seed)
        pushed = {"vx_range": (speed, speed), **straight, "push": True}
        return Scenario(name, overrides=pushed, levels=levels, draws=draws, timing=timing)

    if suite == "push":
        return [benchmark("push", push_speed)]
    if suite == "push-fixed-phase":
        timing.start(base)
        pushed = {"vx_range": (push_speed, push_speed), **straight, "push": True}
        return [
            Scenario(name, overrides=pushed, levels=PUSH_LEVELS, directions=dirs, timing=timing)
            for name, dirs in PUSH_DIRECTIONS.items()
        ]
    nominal = {
        "randomize": True,
        "friction_range": (friction, friction),
        "mass_scale_range": (1.0, 1.0),
        "torso_mass_offset_range": (0.0, 0.0),
        "kp_scale_range": (1.0, 1.0),
    }

    def mismatch(name: str, pool: str, **pinned: Any) -> Scenario:
        return Scenario(name, overrides={**nominal, **pinned}, pool=pool)

    if suite == "mismatch":
        m = 0.2 * torso_mass
        return [
            mismatch("mismatch-torso+20%", MISMATCH_POOL, torso_mass_offset_range=(m, m)),
            mismatch("mismatch-friction-0.4", MISMATCH_POOL, friction_range=(0.4, 0.4)),
            mismatch("mismatch-kp-20%", MISMATCH_POOL, kp_scale_range=(0.8, 0.8)),
        ]
    if suite == "rough":
        return [Scenario("rough", overrides={"terrain": "rough"}, optional=True)]
    if suite == "envelope":

        def command(vx: float, vy: float = 0.0, w: float = 0.0) -> dict[str, Any]:
            return {"vx_range": (vx, vx), "vy_range": (vy, vy), "yaw_rate_range": (w, w)}

        steps = {"max_episode_steps": ENVELOPE_EPISODE_STEPS}
        rough = {"terrain": "rough", "rough_amplitude": ENVELOPE_ROUGH_AMPLITUDE}
        cm = f"{100 * ENVELOPE_ROUGH_AMPLITUDE:g}cm"
        vy, w = ENVELOPE_SIDEWAYS, ENVELOPE_TURNING
        kp, mu, ticks = ENVELOPE_KP_SCALE, ENVELOPE_FRICTION, ENVELOPE_LATENCY
        pool, (kp_name, mu_name, ticks_name) = ENVELOPE_MISMATCH_POOL, ENVELOPE_MISMATCH
        return [
            *(
                Scenario(f"speed-{v:g}", overrides={**command(v), **steps}, optional=True)
                for v in ENVELOPE_SPEEDS
            ),
            Scenario(f"sideways-{vy:g}", overrides=command(0.0, vy=vy), optional=True),
            Scenario(f"turning-{w:g}", overrides=command(0.0, w=w), optional=True),
            *(
                Scenario(f"rough-{cm}-{v:g}", overrides={**rough, **command(v)}, optional=True)
                for v in ENVELOPE_ROUGH_SPEEDS
            ),
            benchmark(f"push-{ENVELOPE_PUSH_SPEED:g}", ENVELOPE_PUSH_SPEED),
            mismatch(kp_name, pool, kp_scale_range=(kp, kp)),
            mismatch(mu_name, pool, friction_range=(mu, mu)),
            mismatch(ticks_name, pool, latency=ticks),
        ]
    raise ValueError(f"unknown suite {suite!r}; known: {[*SUITES, 'all']}")


def push_scenario(name: str, base: WalkEnvConfig, robot, push_step: int | None = None) -> Scenario:
    """The fixed-phase push suite's scenario ``name`` (a key of :data:`PUSH_DIRECTIONS`) for the
    env config ``base``, on ``robot``'s model (a :class:`lipgym.robots.RobotModel`)."""
    if name not in PUSH_DIRECTIONS:
        raise ValueError(f"scenario must be one of {sorted(PUSH_DIRECTIONS)}, got {name!r}")
    model = robot.model
    (scenario,) = [
        s
        for s in build_suite(
            "push-fixed-phase",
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
