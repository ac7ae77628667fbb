"""One walking run of the plan-only controller, as data: the command (or a schedule of them),
the duration, the start's perturbation and the push (:class:`WalkScenario`), and the helpers
that build one (:func:`push_phase_time`, :func:`joystick_commands`), and what a run measured
(:class:`WalkResult`). Run it with :func:`lipgym.walk.simulate_walk`."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from lipgym.control import ControllerConfig

__all__ = [
    "JOYSTICK_RANGES",
    "PUSH_DIRS",
    "WalkResult",
    "WalkScenario",
    "joystick_commands",
    "push_phase_time",
    "push_unit",
]

PUSH_DIRS = {"x": (1.0, 0.0), "-x": (-1.0, 0.0), "y": (0.0, 1.0), "-y": (0.0, -1.0)}


def push_unit(push_dir: str) -> tuple[float, float]:
    """The world-frame unit vector of ``push_dir``: an axis name or an angle in degrees."""
    if push_dir in PUSH_DIRS:
        return PUSH_DIRS[push_dir]
    try:
        deg = float(push_dir)
    except ValueError:
        deg = math.nan
    if not math.isfinite(deg):
        raise ValueError(
            f"push_dir must be one of {sorted(PUSH_DIRS)} or an angle in degrees, got {push_dir!r}"
        )
    return math.cos(math.radians(deg)), math.sin(math.radians(deg))


def push_phase_time(config: ControllerConfig, phase: float, step: int = 4) -> float:
    """Walking time (s) at the fraction ``phase`` in [0, 1) of the stride (two steps) from step
    ``step``'s lift-off (1: the first swing), as the push benchmark draws its starts."""
    if not (math.isfinite(phase) and 0.0 <= phase < 1.0):
        raise ValueError(f"push_phase must be in [0, 1), got {phase}")
    return config.gait.lift_off(step) + 2.0 * phase * config.gait.step_duration


#: a random joystick's default ranges (vx m/s, vy m/s, yaw rate rad/s)
JOYSTICK_RANGES = {"vx": (-0.1, 0.5), "vy": (-0.2, 0.2), "yaw_rate": (-0.5, 0.5)}


def joystick_commands(
    duration: float,
    seed: int,
    vx: tuple[float, float] = JOYSTICK_RANGES["vx"],
    vy: tuple[float, float] = JOYSTICK_RANGES["vy"],
    yaw_rate: tuple[float, float] = JOYSTICK_RANGES["yaw_rate"],
    hold: tuple[float, float] = (3.0, 5.0),
) -> tuple[tuple[float, float, float, float], ...]:
    """A random joystick over ``duration`` s of walking: a command drawn uniformly within the
    ranges (m/s, m/s, rad/s) every ``hold`` s (drawn uniformly), the first at 0; for
    :attr:`WalkScenario.commands` (the same ``seed`` gives the same schedule)."""
    rng = np.random.default_rng(seed)
    out, t = [], 0.0
    while t < duration:
        out.append((t, *(float(rng.uniform(*r)) for r in (vx, vy, yaw_rate))))
        t += float(rng.uniform(*hold))
    return tuple(out)


@dataclass(frozen=True)
class WalkScenario:
    """One walking run.

    Attributes:
        speed, lateral, yaw_rate: the command (m/s, m/s, rad/s).
        duration: walking time before the stop (s).
        stand: standing time after the stop is commanded (s).
        seed: perturbs the initial joint angles and velocities.
        init_noise: size of that perturbation (rad, rad/s).
        settle: standing time before walking starts (s).
        push_impulse: impulse at the pelvis (N·s), 0 for none.
        push_dir: "x", "-x", "y", "-y" (world frame) or an angle in degrees from x.
        push_time: walking time at which the push starts (s).
        push_duration: the push is a constant force over this window (s).
        step_adjust: online step adjustment on/off (None: the controller's default).
        record: keep time series for plots.
        commands: command changes during the walk, ``(t, vx, vy, yaw_rate)`` each (walking
            time in s, increasing; m/s, m/s, rad/s): from ``t`` on the robot follows that
            command (:func:`joystick_commands` draws a random one).
    """

    speed: float = 0.25
    lateral: float = 0.0
    yaw_rate: float = 0.0
    duration: float = 10.0
    stand: float = 2.0
    seed: int = 0
    init_noise: float = 0.01
    settle: float = 0.3
    push_impulse: float = 0.0
    push_dir: str = "x"
    push_time: float = 3.0
    push_duration: float = 0.1
    step_adjust: bool | None = None
    record: bool = False
    commands: tuple[tuple[float, float, float, float], ...] = ()

    def __post_init__(self) -> None:
        push_unit(self.push_dir)
        times = [c[0] for c in self.commands]
        if any(len(c) != 4 or not all(math.isfinite(x) for x in c) for c in self.commands):
            raise ValueError("commands must be finite (t, vx, vy, yaw_rate) tuples")
        if times != sorted(times) or (times and times[0] < 0.0):
            raise ValueError(f"commands times must be increasing and >= 0 s, got {times}")
        for name in ("duration", "stand", "settle", "push_duration", "init_noise"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not (math.isfinite(self.push_impulse) and self.push_impulse >= 0):
            raise ValueError(f"push_impulse must be finite and >= 0 N·s, got {self.push_impulse}")


@dataclass
class WalkResult:
    """Metrics of a run (SI units) and, if recorded, its time series.

    Attributes:
        distance_m: path length of the measured CoM, sway averaged out over one stride.
        mean_speed_mps: ``distance_m`` over the walking time (before the stop).
        fell, fall_time_s: a fall (pelvis < 0.45 m, tilt > 0.7 rad or a non-foot body on the
            floor) and its time (s of walking), or None.
        duration_s: simulated time from the start of walking to the end or the fall (s).
        com_rms_m: RMS of the horizontal distance of the measured CoM from the plan.
        zmp_rms_m: RMS of the measured ZMP (contact CoP) from the plan's ZMP reference.
        zmp_outside_fraction: share of ticks with the measured ZMP more than 1 mm outside the
            support polygon of the loaded feet.
        max_torque_ratio: the largest |leg joint torque| / its limit over the run.
        steps: footsteps landed.
        controller_us_per_tick, controller_us_per_20ms: median controller wall time.
        realtime_factor: simulated time / wall time of the whole loop.
        push_delivered_Ns: impulse actually applied at the pelvis (N·s).
        step_adjustments: how many touchdowns moved the next footstep.
    """

    distance_m: float
    mean_speed_mps: float
    fell: bool
    fall_time_s: float | None
    duration_s: float
    com_rms_m: float
    zmp_rms_m: float
    zmp_outside_fraction: float
    max_torque_ratio: float
    steps: int
    controller_us_per_tick: float
    controller_us_per_20ms: float
    realtime_factor: float
    push_delivered_Ns: float
    step_adjustments: int
    series: dict[str, NDArray[np.float64]] = field(default_factory=dict, repr=False)

    def metrics(self) -> dict[str, float | bool | int | None]:
        """The metrics as a JSON-ready dict (no time series)."""
        out = dataclasses.asdict(self)
        out.pop("series")
        return out
