"""Online step adjustment (lipgym.control.step_adjust).

- The solve is eq. 23 with two basis functions: after an adjustment the rebuilt plan starts at the
  measured DCM and asks exactly the ankle share ``m`` of the stance sole (planner only, no physics).
- In real MuJoCo walks (``simulate_walk``, the controller as it is wired): a push during single
  support moves the footsteps that land after it toward the push; without a push the dead band
  leaves every footstep where the plan put it (the walk is the ``step_adjust=False`` walk).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from lipgym.control import ControllerConfig, StepAdjustConfig, StepAdjuster
from lipgym.gait import Command, GaitConfig, GaitPlanner
from lipgym.lip import BoundedCoM, basis_step
from lipgym.robots import G1, load_model
from lipgym.walk import WalkScenario, simulate_walk

# ---------------------------------------------------------------------------- planner only


def _planner_in_swing(k: int = 3, into: float = 0.25):
    gait = GaitConfig()
    w = 0.5 * gait.step_width
    planner = GaitPlanner(
        gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], [0.0, 0.0], command=Command(0.25)
    )
    t = planner.plan.t_lift[k] + into
    planner.update(t)
    return gait, planner, t


def _s(gait: GaitConfig, t: float, t_land: float) -> float:
    u = basis_step(t_land, gait.double_support, t0=t, kind=gait.transfer)
    return BoundedCoM(u, gait.omega, xs0=0.0).xu0


def _measured(gait, planner, t, extra_xi):
    """A measured CoM state: the plan's, with the DCM moved by ``extra_xi`` (velocity only)."""
    ref = planner.reference(t)
    return ref.com_pos.copy(), ref.com_vel + gait.omega * np.asarray(extra_xi, dtype=float)


def test_mid_swing_step_solves_eq23_and_leaves_the_ankle_share():
    gait, planner, t = _planner_in_swing()
    k = 3
    plan = planner.plan
    cfg = StepAdjustConfig(enabled=True)
    adj = StepAdjuster(cfg, gait)
    s = _s(gait, t, plan.t_land[k])
    assert 0.1 < s < 0.5  # 0.35 s before the landing
    before = plan.placements[k].xy.copy()
    stance = plan.placements[k - 1]
    offset = plan.reference(t).zmp - stance.xy  # the plan's own ZMP offset on the sole (≈ 0)
    e_x = 0.06  # DCM error forward (m), beyond the ankle band
    com, vel = _measured(gait, planner, t, [e_x, 0.0])
    assert adj.update(planner, t, com, vel)
    # eq. 23: E = δ s + m (1 − s), m = ankle_x (the error is beyond what the sole can take)
    big_e = e_x + offset[0] * (1.0 - s)
    expected = (big_e - cfg.ankle_x * (1.0 - s)) / s
    assert 0.01 < expected < cfg.max_forward
    moved = planner.plan.placements[k].xy - before
    assert moved[0] == pytest.approx(expected, abs=1e-9)
    assert moved[1] == pytest.approx(0.0, abs=1e-12)
    assert adj.n_adjustments == 1
    # the rebuilt plan is bounded from the measured state and asks the sole for exactly m
    new = planner.reference(t)
    assert new.dcm[0] == pytest.approx(com[0] + vel[0] / gait.omega, abs=1e-9)
    assert planner.plan.correction[0] == pytest.approx(cfg.ankle_x, abs=1e-9)
    # the swing foot is re-targeted in the air, continuously
    pose, _ = planner.plan.swings[k].evaluate(t)
    old_pose, _ = plan.swings[k].evaluate(t)
    np.testing.assert_allclose(pose, old_pose, atol=1e-12)
    assert planner.plan.swings[k].target[0] == pytest.approx(before[0] + expected, abs=1e-9)
    # re-solving right away finds nothing left to do
    assert not adj.update(planner, t, com, vel)


def test_error_inside_the_ankle_band_moves_nothing():
    gait, planner, t = _planner_in_swing()
    cfg = StepAdjustConfig(enabled=True)
    adj = StepAdjuster(cfg, gait)
    plan = planner.plan
    com, vel = _measured(gait, planner, t, [0.03, 0.01])  # inside 0.05/0.02 × (1 − s)
    assert not adj.update(planner, t, com, vel)
    assert planner.plan is plan
    assert adj.n_adjustments == 0


def test_limits_and_foot_separation():
    gait, planner, t = _planner_in_swing()  # the right foot swings
    k = 3
    cfg = StepAdjustConfig(enabled=True)
    before = planner.plan.placements[k].xy.copy()
    stance = planner.plan.placements[k - 1].xy.copy()
    adj = StepAdjuster(cfg, gait)
    com, vel = _measured(gait, planner, t, [1.0, 0.0])  # far beyond any step
    assert adj.update(planner, t, com, vel)
    moved = planner.plan.placements[k].xy - before
    assert moved[0] == pytest.approx(cfg.max_forward, abs=1e-9)
    # what the step could not take stays in the plan (bounded from the measured state)
    assert planner.plan.correction[0] > cfg.ankle_x
    # toward the stance foot (+y for the right foot): at most max_inward, never closer than
    # min_foot_separation
    gait, planner, t = _planner_in_swing()
    adj = StepAdjuster(cfg, gait)
    com, vel = _measured(gait, planner, t, [0.0, 1.0])
    assert adj.update(planner, t, com, vel)
    after = planner.plan.placements[k].xy
    assert after[1] - before[1] == pytest.approx(cfg.max_inward, abs=1e-9)
    assert stance[1] - after[1] >= gait.min_foot_separation - 1e-9
    # away from it: a wide step cannot also be a long one
    gait, planner, t = _planner_in_swing()
    adj = StepAdjuster(cfg, gait)
    com, vel = _measured(gait, planner, t, [1.0, -1.0])
    assert adj.update(planner, t, com, vel)
    fwd, out = planner.plan.placements[k].xy - before
    out = -out
    assert fwd > 0 and out > 0
    assert (fwd / cfg.max_forward) ** 2 + (out / cfg.max_outward) ** 2 == pytest.approx(1.0)


def test_step_timing_lands_sooner_only_when_the_step_is_beyond_its_limits():
    k = 3
    cfg = StepAdjustConfig(enabled=True, step_timing=True)
    # within the limits at the planned landing: the timing is left alone
    gait, planner, t = _planner_in_swing(into=0.15)
    planned = planner.plan.t_land[k]
    adj = StepAdjuster(cfg, gait)
    assert adj.update(planner, t, *_measured(gait, planner, t, [0.06, 0.0]))
    assert adj.n_retimes == 0 and planner.plan.t_land[k] == planned
    # beyond them: the latest landing on the grid whose step fits (eq. 23 with s of that landing)
    gait, planner, t = _planner_in_swing(into=0.15)
    before = planner.plan.placements[k].xy.copy()
    adj = StepAdjuster(cfg, gait)
    com, vel = _measured(gait, planner, t, [0.09, 0.0])
    assert adj.update(planner, t, com, vel)
    t_new = planner.plan.t_land[k]
    assert adj.n_retimes == 1 and t_new < planned - 1e-9
    n_grid = (planned - t_new) / cfg.timing_resolution
    assert n_grid == pytest.approx(round(n_grid), abs=1e-9)
    moved = planner.plan.placements[k].xy - before
    assert 0.5 * cfg.max_forward < moved[0] < cfg.max_forward  # fits: not clipped
    # landed one grid step later, the same error would ask more than the limit
    gait2, planner2, _ = _planner_in_swing(into=0.15)
    planner2.land_earlier(k, t_new + cfg.timing_resolution, t)
    planner2.replan(t)
    late = StepAdjuster(StepAdjustConfig(enabled=True), gait2)
    assert late.update(planner2, t, com, vel)
    moved_late = planner2.plan.placements[k].xy - before
    assert moved_late[0] == pytest.approx(cfg.max_forward, abs=1e-9)
    # far beyond: the earliest landing allowed, clipped step
    gait, planner, t = _planner_in_swing(into=0.15)
    adj = StepAdjuster(cfg, gait)
    assert adj.update(planner, t, *_measured(gait, planner, t, [1.0, 0.0]))
    plan = planner.plan
    earliest = max(t + cfg.min_time_to_land, plan.t_lift[k] + cfg.min_single_support)
    assert plan.t_land[k] == pytest.approx(earliest, abs=cfg.timing_resolution + 1e-9)
    assert plan.t_land[k] >= earliest - 1e-9
    # a step cut across the heading only (far outward) moves the landing unless timing_lateral
    for lateral, retimes in ((True, 1), (False, 0)):
        gait, planner, t = _planner_in_swing(into=0.15)
        adj = StepAdjuster(replace(cfg, timing_lateral=lateral), gait)
        assert adj.update(planner, t, *_measured(gait, planner, t, [0.0, -1.0]))
        assert adj.n_retimes == retimes
    gait, planner, t = _planner_in_swing(into=0.15)
    adj = StepAdjuster(replace(cfg, timing_lateral=False), gait)
    assert adj.update(planner, t, *_measured(gait, planner, t, [1.0, 0.0]))
    assert adj.n_retimes == 1  # along it: as before
    with pytest.raises(ValueError, match="recovery_double_support must be in"):
        StepAdjuster(StepAdjustConfig(recovery_double_support=0.5), GaitConfig())
    with pytest.raises(ValueError, match="timing_resolution"):
        StepAdjustConfig(timing_resolution=0.0)
    with pytest.raises(ValueError, match="min_time_to_land"):
        StepAdjustConfig(min_time_to_land=-0.1)


def test_step_timing_moves_the_swinging_foot_when_the_rebuild_drops_old_footsteps():
    """The rebuild after a sooner landing may drop footsteps behind the stance foot (the plan
    keeps a short history): the step is then solved and applied for the swinging foot still."""
    gait = GaitConfig()
    w = 0.5 * gait.step_width
    planner = GaitPlanner(
        gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], [0.0, 0.0], command=Command(0.25)
    )
    k = 6  # no rebuild since the start: the history is still all there
    t = planner.plan.t_lift[k] + 0.15
    before = planner.plan.placements[k]
    planned = planner.plan.t_land[k]
    cfg = StepAdjustConfig(enabled=True, step_timing=True)
    adj = StepAdjuster(cfg, gait)
    assert adj.update(planner, t, *_measured(gait, planner, t, [1.0, 0.0]))
    plan = planner.plan
    assert plan.first_index > 0 and adj.n_retimes == 1  # footsteps were dropped
    j = k - plan.first_index
    assert plan.t_land[j] < planned
    moved = plan.placements[j].xy - before.xy
    assert moved[0] == pytest.approx(cfg.max_forward, abs=1e-9)
    np.testing.assert_allclose(plan.swings[j].target[:2], plan.placements[j].xy, atol=1e-12)


def test_disabled_does_nothing_and_validation():
    gait, planner, t = _planner_in_swing()
    adj = StepAdjuster(StepAdjustConfig(enabled=False), gait)
    com, vel = _measured(gait, planner, t, [1.0, 1.0])
    assert not adj.update(planner, t, com, vel)
    with pytest.raises(ValueError):
        StepAdjustConfig(gain=-1.0)
    with pytest.raises(ValueError):
        StepAdjustConfig(max_outward=float("nan"))


# ---------------------------------------------------------------------------- MuJoCo walks

PUSH_TIME = 4.099  # 17 % into the single support on the right foot (the left swings 4.0–4.6)


@pytest.fixture(scope="module")
def robot():
    return load_model(G1)


def _walk(robot, enabled, impulse=0.0, direction="y", duration=PUSH_TIME + 2.2, seed=3):
    scenario = WalkScenario(
        speed=0.25,
        duration=duration,
        stand=0.0,
        seed=seed,
        push_impulse=impulse,
        push_dir=direction,
        push_time=PUSH_TIME,
        record=True,
    )
    config = ControllerConfig(step_adjust=StepAdjustConfig(enabled=enabled))
    return simulate_walk(scenario, robot, config)


def _landings(result, t_from: float) -> list[tuple[int, float, np.ndarray]]:
    """(side, time, planned sole xy) of each stance that starts after ``t_from``."""
    t = result.series["t"]
    feet = result.series["feet"]
    out = []
    for side in (0, 1):
        on = feet[:, side, 2] <= 1e-9
        for start in np.flatnonzero(on[1:] & ~on[:-1]) + 1:
            if t[start] < t_from:
                continue
            end = start
            while end + 1 < len(on) and on[end + 1]:
                end += 1
            out.append((side, float(t[start]), feet[end, side, :2].copy()))
    return sorted(out, key=lambda x: x[1])


@pytest.mark.parametrize(
    "direction,impulse,axis,sign",
    [("y", 7.0, 1, 1.0), ("-y", 3.0, 1, -1.0), ("x", 10.0, 0, 1.0)],
)
def test_push_moves_next_footsteps_toward_it(robot, direction, impulse, axis, sign):
    calm = _walk(robot, True)
    pushed = _walk(robot, True, impulse=impulse, direction=direction)
    assert not calm.fell and calm.step_adjustments == 0
    assert pushed.push_delivered_Ns == pytest.approx(impulse, rel=1e-9)
    assert pushed.step_adjustments >= 1
    a, b = _landings(calm, PUSH_TIME)[:2], _landings(pushed, PUSH_TIME)[:2]
    assert len(a) == len(b) == 2
    shifts = []
    for (side0, t0, p0), (side1, t1, p1) in zip(a, b, strict=True):
        assert side0 == side1 and t0 == pytest.approx(t1)
        shifts.append(sign * (p1[axis] - p0[axis]))
    assert max(shifts) > 0.01  # a footstep moved at least 1 cm toward the push
    assert min(shifts) > -0.005  # and none away from it


def test_no_push_no_adjustment(robot):
    """Unpushed: the dead band keeps every footstep, so the walk is the step_adjust=False one."""
    on = _walk(robot, True, duration=8.0, seed=1)
    off = _walk(robot, False, duration=8.0, seed=1)
    assert not on.fell and not off.fell
    assert on.step_adjustments == 0
    np.testing.assert_array_equal(on.series["feet"], off.series["feet"])
    assert on.com_rms_m == off.com_rms_m


# ---------------------------------------------------------------------------- the push benchmark


def test_bench_push_trials_and_delivered_impulse(robot):
    """benchmarks/bench_push.py: fixed, balanced trials; the full nominal impulse is delivered."""
    import bench_push as bench  # benchmarks/ is on pytest's pythonpath (pyproject.toml)

    trials = bench.make_trials(20)
    assert trials == bench.make_trials(20)
    assert sorted({t.step for t in trials}) == [4, 5, 6, 7]
    assert sum(t.stance == "left" for t in trials) == 10
    assert {t.phase for t in trials} == {0.1, 0.2, 0.3, 0.4, 0.5}
    dt = robot.model.opt.timestep
    for t in trials:  # on the physics time grid (simulate_walk counts the pushed steps)
        assert t.push_time == pytest.approx(round(t.push_time / dt) * dt, abs=1e-9)
    res = bench.run_trial(trials[0], "x", 3.0, False, robot)
    assert res.survived
    assert res.delivered_Ns == pytest.approx(3.0, rel=1e-9)


# ---------------------------------------------------------------------------- across episodes


def test_env_reset_forgets_the_adjustments():
    """An env reused across episodes walks a seed's episode as a fresh env does, bit for bit.

    The adjuster keys each moved footstep's base by its global placement index, which the next
    episode's plan starts again: without a reset the second episode's footsteps were limited
    around the first one's (and every episode after the first of a training env fell ≈ 5 s in).
    """
    import gymnasium as gym

    import lipgym  # noqa: F401  (registers the envs)

    kwargs = {
        "controller.step_adjust.enabled": True,
        "perturbation.push": True,
        "push_impulse_range": (9.0, 9.0),
        "push_interval_range": (1.5, 1.5),
        "vx_range": (0.25, 0.25),
    }

    def episode(env, seed, steps):
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(steps):
            obs, *_ = env.step(np.zeros(env.action_space.shape))
            out.append(obs)
        return np.array(out), env.unwrapped.controller.adjuster.n_adjustments

    reused = gym.make("lipgym/G1Walk-v0", **kwargs)
    _, n_first = episode(reused, 3, 200)
    assert n_first >= 1  # the first episode did move footsteps
    again, n_again = episode(reused, 4, 200)
    fresh, n_fresh = episode(gym.make("lipgym/G1Walk-v0", **kwargs), 4, 200)
    assert n_again == n_fresh >= 1
    np.testing.assert_array_equal(again, fresh)
