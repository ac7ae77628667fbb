"""Recovery stepping (lipgym.control.recovery).

- The box-bounded minimum-norm solve is the exact optimum (checked against every active set).
- ``transfer_value`` is eq. 16 of the held unit step, before and during its transfer.
- The recovery's closed-form ``x_u*`` (the sum of step basis functions) is the plan's own.
- A DCM error mid-swing moves the swinging foot toward it within its reach, and the rebuilt plan
  starts at the measured DCM (eq. 16–18); beyond reach a sooner landing is chosen.
- In MuJoCo: an unpushed walk makes no change; a pushed one re-plans and walks on.
"""

from __future__ import annotations

import bisect
import dataclasses
import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lipgym.control import RecoveryConfig, RecoveryStepper, controller_preset
from lipgym.control.step_basis import min_norm_box, transfer_value
from lipgym.errors import ConfigError
from lipgym.gait import Command, GaitConfig, GaitPlanner
from lipgym.lip import BoundedCoM, basis_step
from lipgym.robots import G1, load_model
from lipgym.walk import WalkScenario, push_phase_time, simulate_walk


def _brute_force(b, a, lo, hi, w):
    """The optimum over every active set (each variable free, at its lower or upper bound)."""
    best, best_v = math.inf, None
    n = len(a)
    for pattern in itertools.product((0, 1, 2), repeat=n):
        v = np.where(np.array(pattern) == 1, lo, np.where(np.array(pattern) == 2, hi, 0.0))
        free = np.array(pattern) == 0
        rest = b - a[~free] @ v[~free]
        if free.any():
            g = a[free] / w[free]
            v[free] = rest / (a[free] @ g) * g
        if np.any(v < lo - 1e-12) or np.any(v > hi + 1e-12):
            continue
        r = b - a @ v
        cost = 1e6 * r * r + w @ (v * v)
        if cost < best - 1e-12:
            best, best_v = cost, v
    return best_v


@settings(max_examples=200, deadline=None)
@given(
    b=st.floats(-1.0, 1.0),
    a=st.lists(st.floats(0.01, 1.0), min_size=3, max_size=3),
    lo=st.lists(st.floats(-0.5, 0.0), min_size=3, max_size=3),
    span=st.lists(st.floats(0.0, 0.5), min_size=3, max_size=3),
    w=st.lists(st.floats(1e-3, 10.0), min_size=3, max_size=3),
)
def test_min_norm_box_is_the_exact_optimum(b, a, lo, span, w):
    a, lo, w = np.array(a), np.array(lo), np.array(w)
    hi = lo + np.array(span)
    v, r = min_norm_box(np.array(b), a, lo, hi, w)
    assert np.all(v >= lo - 1e-12) and np.all(v <= hi + 1e-12)
    assert r == pytest.approx(b - a @ v, abs=1e-12)
    ref = _brute_force(b, a, lo, hi, w)
    # the same residual, and where the bounds leave room the same weighted minimum norm
    assert abs(r) == pytest.approx(abs(b - a @ ref), abs=1e-9)
    assert w @ (v * v) == pytest.approx(w @ (ref * ref), rel=1e-6, abs=1e-12)


def test_min_norm_box_batches_and_reports_what_the_bounds_cannot_meet():
    lever = np.array([[1.0, 0.5, 0.1], [1.0, 0.5, 0.1]])
    lo, hi = np.full((2, 3), -0.1), np.full((2, 3), 0.1)
    v, r = min_norm_box(np.array([0.01, 1.0]), lever, lo, hi, np.array([1e-4, 1.0, 1.0]))
    assert v[0, 0] == pytest.approx(0.01, rel=1e-3) and r[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(v[1], hi[1])  # all on their bounds
    assert r[1] == pytest.approx(1.0 - 0.16)


@pytest.mark.parametrize("tau", [-0.9, -0.3, 0.0, 0.05, 0.1, 0.19, 0.25])
def test_transfer_value_is_eq16_of_the_held_unit_step(tau):
    gait = GaitConfig()
    u = basis_step(1.0, gait.double_support, t0=0.0, kind=gait.transfer)
    want = float(BoundedCoM(u, gait.omega, xs0=0.0).divergent(1.0 + tau))
    assert transfer_value(tau, gait.double_support, gait.omega) == pytest.approx(want, abs=2e-4)


def _walking_planner():
    gait = GaitConfig()
    w = 0.5 * gait.step_width
    planner = GaitPlanner(gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], command=Command(0.25))
    return gait, planner


@pytest.mark.parametrize("t", [2.45, 2.9, 3.05, 3.25, 3.5])
def test_the_closed_form_divergent_component_is_the_plans(t):
    gait, planner = _walking_planner()
    planner.update(t)
    plan = planner.plan
    k = bisect.bisect_right(plan.t_lift, t) - 1
    z = [p.xy for p in plan.placements]
    z[-1] = 0.5 * (z[-1] + z[-2])  # the stop: between the feet
    total = z[k - 1].copy()
    for j in range(k, len(z)):
        d = plan.transfers[j] if j < len(z) - 1 else gait.stop_duration
        total += (z[j] - z[j - 1]) * transfer_value(t - plan.t_land[j], d, gait.omega)
    np.testing.assert_allclose(total, plan.reference(t).dcm, atol=2e-4)


def _in_swing(planner, k: int = 4, into: float = 0.15) -> float:
    t = planner.plan.t_lift[k] + into
    planner.update(t)
    return t


def test_a_dcm_ahead_moves_the_swinging_foot_and_reanchors_the_plan():
    gait, planner = _walking_planner()
    rec = RecoveryStepper(RecoveryConfig(enabled=True, reach_forward=0.4), gait)  # within reach
    t = _in_swing(planner)
    k = bisect.bisect_right(planner.plan.t_lift, t) - 1
    target = planner.plan.placements[k].xy.copy()
    ref = planner.reference(t)
    assert not rec.update(planner, t, ref.com_pos, ref.com_vel)  # on the plan: no change
    vel = ref.com_vel + gait.omega * np.array([0.08, 0.0])  # 8 cm ahead: beyond the sole
    assert rec.update(planner, t, ref.com_pos, vel)
    moved = planner.plan.placements[k].xy - target
    assert moved[0] > 0.05 and abs(moved[1]) < 0.01  # forward, beyond the ankle band
    new = planner.reference(t)
    np.testing.assert_allclose(new.dcm, ref.com_pos + vel / gait.omega, atol=1e-9)  # eq. 16
    d = rec.decisions[-1]
    assert d.index == planner.plan.first_index + k
    assert np.all(np.abs(d.residual) < 1e-9)


def test_beyond_reach_the_swinging_foot_lands_sooner_within_its_limits():
    gait, planner = _walking_planner()
    cfg = RecoveryConfig(enabled=True)
    rec = RecoveryStepper(cfg, gait)
    t = _in_swing(planner, into=0.1)
    k = bisect.bisect_right(planner.plan.t_lift, t) - 1
    t_land, t_lift = planner.plan.t_land[k], planner.plan.t_lift[k]
    ref = planner.reference(t)
    vel = ref.com_vel + gait.omega * np.array([0.25, 0.0])  # far beyond one step
    assert rec.update(planner, t, ref.com_pos, vel)
    plan = planner.plan
    assert plan.t_land[k] < t_land
    assert plan.t_land[k] >= max(t + cfg.min_time_to_land, t_lift + cfg.min_single_support) - 1e-9
    stance, landing = plan.placements[k - 1], plan.placements[k]
    assert landing.x - stance.x <= cfg.reach_forward + 1e-9
    assert abs(landing.y - stance.y) >= cfg.min_width - 1e-9  # the feet do not cross


def test_set_single_support_moves_every_later_step():
    gait, planner = _walking_planner()
    t = _in_swing(planner)
    k = bisect.bisect_right(planner.plan.t_lift, t) - 1
    before = planner.plan
    planner.set_single_support(k + 1, 0.4, t)
    after = planner.replan(t)
    assert after.t_land[k + 1] - after.t_lift[k + 1] == pytest.approx(0.4)
    shift = after.t_land[k + 1] - before.t_land[k + 1]
    assert shift == pytest.approx(0.4 - gait.single_support)
    np.testing.assert_allclose(np.array(after.t_land[k + 2 :]) - before.t_land[k + 2 :], shift)
    with pytest.raises(ValueError, match="has lifted off"):
        planner.set_single_support(k, 0.4, t)


def test_recovery_config_rejects_bad_values():
    with pytest.raises(ConfigError, match=r"recovery\.reach_forward"):
        RecoveryConfig(reach_forward=-0.1)
    with pytest.raises(ConfigError, match="min_width"):
        RecoveryConfig(min_width=0.5, max_width=0.4)
    with pytest.raises(ValueError, match="push_phase"):
        push_phase_time(controller_preset("recovery"), 1.0)


# ---------------------------------------------------------------------------- MuJoCo


@pytest.fixture(scope="module")
def robot():
    return load_model(G1)


def test_an_unpushed_walk_changes_nothing(robot):
    cfg = controller_preset("recovery")
    res = simulate_walk(WalkScenario(speed=0.25, duration=8.0, stand=1.0, record=True), robot, cfg)
    assert not res.fell
    assert len(res.series["recovery"]) == 0


def _pushed(impulse: float, direction: str, push_time: float, **kwargs) -> WalkScenario:
    """A walk at 0.25 m/s for 8 s (``kwargs`` override) with one push at walking time
    ``push_time`` (s)."""
    settings = {"speed": 0.25, "duration": 8.0, "stand": 1.0, **kwargs}
    return WalkScenario(push_impulse=impulse, push_dir=direction, push_time=push_time, **settings)


def test_a_pushed_walk_replans_and_walks_on(robot):
    cfg = controller_preset("recovery")
    res = simulate_walk(_pushed(8.0, "180", push_phase_time(cfg, 0.3), record=True), robot, cfg)
    assert res.push_delivered_Ns == pytest.approx(8.0)
    assert len(res.series["recovery"]) > 0
    assert not res.fell


def test_quicker_steps_catch_a_push_the_registered_gait_falls_on(robot):
    # 16 N·s backward, 30 % into the stride: the recovery on 0.8 s steps falls; on 0.49 s steps
    # (quick-recovery) the next landing comes soon enough to catch it and walk on
    for preset, falls in (("recovery", True), ("quick-recovery", False)):
        cfg = controller_preset(preset)
        res = simulate_walk(_pushed(16.0, "180", push_phase_time(cfg, 0.3)), robot, cfg)
        assert res.fell is falls, preset


def test_a_stop_ends_the_walk_where_it_beats_walking_on(robot):
    # 14 N·s backward-left, 70 % into the stride from step 5's lift-off: with stop_and_stand
    # the recovery ends the walk (the swinging foot lands, the other beside it) before the
    # commanded stop at 6 s, and the robot stands
    base = controller_preset("quick-recovery")
    cfg = dataclasses.replace(
        base, recovery=dataclasses.replace(base.recovery, stop_and_stand=True)
    )
    scenario = _pushed(14.0, "135", push_phase_time(cfg, 0.7, 5), duration=6.0, record=True)
    res = simulate_walk(scenario, robot, cfg)
    assert not res.fell
    decisions = res.series["recovery"]
    stops = decisions[decisions[:, 7] > 0.5, 0]
    assert len(stops) and scenario.push_time < stops[0] < scenario.duration
    # off (the preset's default) a stop is never chosen, and walking on covers more ground
    plain = simulate_walk(scenario, robot, base)
    assert not (plain.series["recovery"][:, 7] > 0.5).any()
    assert res.metrics()["distance_m"] < plain.metrics()["distance_m"]
    # during the commanded stop it keeps choosing the last two landings (16 N·s backward, 90 %
    # into the stride: the stop comes while the DCM is still off)
    late = _pushed(16.0, "180", push_phase_time(cfg, 0.9, 5), duration=6.0, record=True)
    res = simulate_walk(late, robot, cfg)
    decisions = res.series["recovery"]
    during = decisions[decisions[:, 0] >= late.duration]
    assert not res.fell and len(during) >= 2 and (during[:, 7] > 0.5).all()


def test_stop_settings_are_checked():
    with pytest.raises(ConfigError, match=r"recovery\.stop_cost"):
        RecoveryConfig(stop_cost=-1.0)
