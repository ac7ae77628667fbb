"""Push-recovery protocol of ``benchmarks/bench_push.py``: fixed trials, survival, 50 % search.

The plan-only walking controller (``lipgym.walk.simulate_walk``) is pushed once per walk; this
module builds the trials, runs them and finds the impulse at 50 % survival. ``bench_push.py`` is
the command line around it (settings, table, JSON).

Protocol. The G1 walks at 0.25 m/s on flat ground (default :class:`~lipgym.gait.GaitConfig`:
0.8 s start, then 0.6 s single + 0.2 s double support per step). A constant horizontal force at
the pelvis, lasting 0.1 s, is applied once during a single support. The trials are fixed per trial
index ``i`` (every impulse level and every direction uses the same ones):

- step ``4 + i mod 4`` (steps 4–7: two with the left foot in stance, two with the right, so the
  lateral directions see as many pushes outward over the stance foot as toward the swing side);
- push start at ``10 % … 50 %`` into that step's single support (``⌈trials/4⌉`` phases evenly
  spaced, phase ``i // 4``), on the physics time grid (``simulate_walk`` counts the pushed steps);
- seed ``i`` (the initial joint perturbation of :class:`~lipgym.walk.WalkScenario`).

A trial survives if the robot has not fallen (``WalkResult.fell``: pelvis below 0.45 m, tilt above
0.7 rad or a non-foot contact) 3 s after the push started: ``duration = push_time + 3``,
``stand = 0`` (the run ends walking). Directions: ``x`` forward, ``-x`` backward, ``y`` left,
``-y`` right (world frame = initial heading). "sagittal" is the weaker of ``x``/``-x``,
"lateral" the weaker of ``y``/``-y``.

Settings: ``off`` (``step_adjust=False``), ``on`` (``step_adjust=True`` with
``mid_swing=False``: the next footstep moves at touchdown only) and ``per-tick``
(``step_adjust=True`` as the controller runs it by default: every control tick of single support
re-targets the swinging foot, plus the touchdown adjustment).

``impulse_at_50`` finds the impulse (N·s) where survival crosses 50 %: it brackets by doubling
(or halving) from ``start`` and then bisects until the bracket is ``tol`` wide; the reported
value interpolates survival linearly between the bracket ends (the highest level measured with
≥ 50 % survival below the lowest level with < 50 %). Survival is not monotone in the impulse
everywhere, and laterally it sits on a plateau at exactly 50 % while the pushes toward the swing
side all survive and those outward over the stance foot all fall: read the curves (``--json``),
not only the crossing. Every level measured is kept, with the impulse that ``simulate_walk``
actually delivered (``push_delivered_Ns``). All of it is deterministic (MuJoCo is, and nothing
here is random) for a given code version: the outcome of single trials near the fall boundary
changes with floating-point-level changes of the controller.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

from lipgym.control import ControllerConfig
from lipgym.gait import Command, GaitConfig, GaitPlanner
from lipgym.robots import G1, LoadedRobot, load_model
from lipgym.walk import WalkScenario, simulate_walk

SPEED = 0.25  # walking speed (m/s)
PUSH_DURATION = 0.1  # s
SURVIVE_AFTER = 3.0  # s after the push start
PHYSICS_DT = 0.002  # the G1 model's physics time step (s)
STEPS = (4, 5, 6, 7)  # steps (1 = the first swing) whose single support is pushed
PHASES = (0.10, 0.50)  # push start, fraction of the single support
DIRECTIONS = ("x", "-x", "y", "-y")
GROUPS = {"sagittal": ("x", "-x"), "lateral": ("y", "-y")}

__all__ = [
    "DIRECTIONS",
    "GROUPS",
    "PUSH_DURATION",
    "SPEED",
    "SURVIVE_AFTER",
    "Level",
    "Search",
    "Trial",
    "TrialResult",
    "impulse_at_50",
    "make_trials",
    "run_trial",
    "single_supports",
    "survival",
    "unpushed_check",
]


@dataclass(frozen=True)
class Trial:
    """One pushed walk: which step, when in its single support, which seed.

    Attributes:
        index: trial index.
        seed: ``WalkScenario.seed``.
        step: pushed step (1 = the first swing, the left foot at 0.8–1.4 s).
        phase: push start as a fraction of that step's single support.
        push_time: push start (s of walking, the plan's time).
        stance: ``"left"`` or ``"right"``, the stance foot during the push.
    """

    index: int
    seed: int
    step: int
    phase: float
    push_time: float
    stance: str


@dataclass(frozen=True)
class TrialResult:
    """Outcome of one trial at one impulse."""

    trial: int
    survived: bool
    fall_time_s: float | None  # plan time of the fall (s), None if it survived
    delivered_Ns: float
    step_adjustments: int


@dataclass
class Level:
    """Survival at one impulse over all trials."""

    impulse_Ns: float
    survival: float
    survived: int
    trials: int
    delivered_min_Ns: float
    delivered_max_Ns: float
    results: list[TrialResult] = field(default_factory=list)


@dataclass
class Search:
    """Result of :func:`impulse_at_50` for one direction and step-adjustment setting."""

    direction: str
    step_adjust: bool
    impulse_50_Ns: float  # interpolated crossing (nan if never bracketed)
    bracket: tuple[float, float]  # (≥ 50 % survival, < 50 % survival) impulses (N·s)
    curve: list[Level]  # every level measured, sorted by impulse
    wall_s: float
    per_tick: bool = False

    @property
    def setting(self) -> str:
        """``"off"``, ``"on"`` (the controller's touchdown adjustment) or ``"per-tick"``."""
        return "off" if not self.step_adjust else ("per-tick" if self.per_tick else "on")

    def table_row(self) -> dict:
        return {
            "direction": self.direction,
            "setting": self.setting,
            "step_adjust": self.step_adjust,
            "per_tick": self.per_tick,
            "impulse_50_Ns": self.impulse_50_Ns,
            "bracket": list(self.bracket),
            "wall_s": self.wall_s,
        }


def _config_for(config: ControllerConfig | None, per_tick: bool) -> ControllerConfig:
    """``per_tick=False``: step adjustment at touchdown only (no mid-swing re-targeting)."""
    config = ControllerConfig() if config is None else config
    if per_tick:
        return config
    sa = replace(config.step_adjust, mid_swing=False)
    return replace(config, step_adjust=sa)


def single_supports(n_steps: int, speed: float = SPEED, gait: GaitConfig | None = None):
    """``[(t_lift, t_land, stance side)]`` of steps 1..n_steps of the default walking plan."""
    gait = GaitConfig() if gait is None else gait
    w = 0.5 * gait.step_width
    planner = GaitPlanner(
        gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], [0.0, 0.0], command=Command(speed)
    )
    plan = planner.plan
    lifted = list(range(2, len(plan.placements) - 1))  # the walking steps (the last is a stop)
    if len(lifted) < n_steps:
        raise ValueError(f"the plan holds {len(lifted)} steps, {n_steps} asked")
    out = []
    for i in lifted[:n_steps]:
        swing = plan.placements[i].side
        out.append((plan.t_lift[i], plan.t_land[i], "right" if swing == 0 else "left"))
    return out


def make_trials(
    n: int = 20, speed: float = SPEED, gait: GaitConfig | None = None, dt: float = PHYSICS_DT
) -> list[Trial]:
    """The ``n`` fixed trials (see the module docstring); push times on the ``dt`` grid."""
    if n < 1:
        raise ValueError(f"need at least one trial, got {n}")
    supports = single_supports(max(STEPS), speed, gait)
    n_phase = math.ceil(n / len(STEPS))
    out = []
    for i in range(n):
        step = STEPS[i % len(STEPS)]
        j = i // len(STEPS)
        frac = PHASES[0] + (PHASES[1] - PHASES[0]) * (j / (n_phase - 1) if n_phase > 1 else 0.0)
        t_lift, t_land, stance = supports[step - 1]
        push_time = round(round((t_lift + frac * (t_land - t_lift)) / dt) * dt, 6)
        out.append(Trial(i, i, step, round(frac, 4), push_time, stance))
    return out


def run_trial(
    trial: Trial,
    direction: str,
    impulse: float,
    step_adjust: bool,
    robot: LoadedRobot,
    config: ControllerConfig | None = None,
    speed: float = SPEED,
    per_tick: bool = False,
) -> TrialResult:
    """Simulate one trial; survived = not fallen ``SURVIVE_AFTER`` s after the push start.

    ``per_tick``: step adjustment every control tick (re-targeting the swing), else at touchdown.
    """
    scenario = WalkScenario(
        speed=speed,
        duration=trial.push_time + SURVIVE_AFTER,
        stand=0.0,
        seed=trial.seed,
        push_impulse=float(impulse),
        push_dir=direction,
        push_time=trial.push_time,
        push_duration=PUSH_DURATION,
        step_adjust=step_adjust,
    )
    res = simulate_walk(scenario, robot, _config_for(config, per_tick))
    return TrialResult(
        trial=trial.index,
        survived=not res.fell,
        fall_time_s=res.fall_time_s,
        delivered_Ns=res.push_delivered_Ns,
        step_adjustments=res.step_adjustments,
    )


def survival(
    direction: str,
    impulse: float,
    step_adjust: bool,
    trials: Sequence[Trial],
    robot: LoadedRobot,
    config: ControllerConfig | None = None,
    speed: float = SPEED,
    per_tick: bool = False,
) -> Level:
    """Survival fraction at ``impulse`` (N·s) over ``trials``."""
    results = [
        run_trial(tr, direction, impulse, step_adjust, robot, config, speed, per_tick)
        for tr in trials
    ]
    ok = sum(r.survived for r in results)
    delivered = [r.delivered_Ns for r in results]
    return Level(
        impulse_Ns=float(impulse),
        survival=ok / len(results),
        survived=ok,
        trials=len(results),
        delivered_min_Ns=min(delivered),
        delivered_max_Ns=max(delivered),
        results=results,
    )


def impulse_at_50(
    direction: str,
    step_adjust: bool,
    trials: int | Sequence[Trial] = 20,
    robot: LoadedRobot | None = None,
    config: ControllerConfig | None = None,
    speed: float = SPEED,
    start: float = 4.0,
    tol: float = 0.25,
    lo_limit: float = 0.25,
    hi_limit: float = 64.0,
    log: Callable[[str], None] | None = None,
    per_tick: bool = False,
) -> Search:
    """Impulse (N·s) at which survival falls to 50 %: bracket by doubling/halving, then bisect.

    Returns the interpolated crossing, the bracket and every level measured (the curve). If
    survival is still ≥ 50 % at ``hi_limit`` (or < 50 % at ``lo_limit``) the bracket is open on
    that side and the value is ``nan``.
    """
    robot = load_model(G1) if robot is None else robot
    dt = float(robot.model.opt.timestep)
    trial_list = make_trials(trials, speed, dt=dt) if isinstance(trials, int) else list(trials)
    wall0 = time.perf_counter()
    levels: dict[float, Level] = {}

    def measure(j: float) -> Level:
        j = round(float(j), 6)
        if j not in levels:
            lv = survival(direction, j, step_adjust, trial_list, robot, config, speed, per_tick)
            levels[j] = lv
            if log:
                name = "off" if not step_adjust else ("per-tick" if per_tick else "on")
                log(f"  {direction:>2} {name:>8} {j:7.3f} N·s: {lv.survived}/{lv.trials} survive")
        return levels[j]

    lo, hi = math.nan, math.nan  # lo: ≥ 50 % survival, hi: < 50 %
    j = start
    if measure(j).survival >= 0.5:
        lo = j
        while j < hi_limit:
            j = min(2 * j, hi_limit)
            if measure(j).survival < 0.5:
                hi = j
                break
            lo = j
    else:
        hi = j
        while j > lo_limit:
            j = max(0.5 * j, lo_limit)
            if measure(j).survival >= 0.5:
                lo = j
                break
            hi = j
    if math.isfinite(lo) and math.isfinite(hi):
        while hi - lo > tol + 1e-9:
            mid = 0.5 * (lo + hi)
            if measure(mid).survival >= 0.5:
                lo = mid
            else:
                hi = mid
        s_lo, s_hi = levels[round(lo, 6)].survival, levels[round(hi, 6)].survival
        w = (s_lo - 0.5) / (s_lo - s_hi) if s_lo > s_hi else 0.5
        value = lo + w * (hi - lo)
    else:
        value = math.nan
    return Search(
        direction=direction,
        step_adjust=step_adjust,
        impulse_50_Ns=value,
        bracket=(lo, hi),
        curve=[levels[k] for k in sorted(levels)],
        wall_s=time.perf_counter() - wall0,
        per_tick=per_tick,
    )


def unpushed_check(
    step_adjust: bool,
    trials: Sequence[Trial],
    robot: LoadedRobot,
    config: ControllerConfig | None = None,
    speed: float = SPEED,
    per_tick: bool = False,
) -> Level:
    """The trials with no push (each walks ``push_time + 3`` s): all should survive."""
    return survival("x", 0.0, step_adjust, trials, robot, config, speed, per_tick)
