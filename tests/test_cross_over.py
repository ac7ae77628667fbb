"""Landings in line with (or across) the stance foot: the swing's route around the stance leg
(lipgym.gait.swing) and the recovery's cross-over region (lipgym.control.recovery).

- A swing through a via point passes it at its time and velocity, is C² there and at the
  instant it was re-planned, and lands at rest on the target.
- ``keep_out_via`` leaves a clear path alone and routes one through the band around the stance
  foot by its nearer corner, in the stance foot's frame (yawed, either side); every routed path
  stays outside the band (property test).
- The planner routes a footstep moved in line in front of the stance foot around it.
- The recovery lands the swinging foot inside ``min_width`` only with ``cross_over`` on, only
  ``cross_clearance`` ahead of or behind the stance foot, and never closer in than
  ``cross_width``.
"""

from __future__ import annotations

import bisect
import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lipgym.control import RecoveryConfig, RecoveryStepper
from lipgym.errors import ConfigError
from lipgym.gait import Command, GaitConfig, GaitPlanner, SwingTrajectory
from lipgym.gait.swing import keep_out_via

L, W = 0.14, 0.11  # the keep-out band: ahead / behind, out on the swing's own side (m)


def _local(p, stance, side):
    c, s = math.cos(stance[2]), math.sin(stance[2])
    dx, dy = p[0] - stance[0], p[1] - stance[1]
    return c * dx + s * dy, side * (-s * dx + c * dy)


def test_a_swing_through_a_via_point_is_c2_and_lands_at_rest():
    sw = SwingTrajectory.between([0.0, 0.2, 0.0], [0.3, 0.0, 0.1], 1.0, 1.5, 0.05)
    via, v_via = [0.14, 0.11, 0.05], [0.5, -0.6, 0.2]
    routed = sw.through(1.1, via, 1.3, v_via, sw.target)
    assert (routed.t_lift, routed.t_land, routed.t_via) == (1.1, 1.5, 1.3)
    pose, rate = routed.evaluate(1.3)
    np.testing.assert_allclose(pose[[0, 1, 3]], via, atol=1e-12)
    np.testing.assert_allclose(rate[[0, 1, 3]], v_via, atol=1e-12)
    eps = 1e-6
    for t in (1.1, 1.3):  # the re-planning instant and the via point: C²
        before = sw if t == 1.1 else routed
        p0, v0 = before.evaluate(t - eps)
        p1, v1 = routed.evaluate(t + eps)
        np.testing.assert_allclose(p1, p0, atol=1e-5)
        np.testing.assert_allclose(v1, v0, atol=1e-4)
        a0 = before.state(t - eps)[2]
        a1 = routed.state(t + eps)[2]
        np.testing.assert_allclose(a1, a0, atol=1e-3)
    pose, rate = routed.evaluate(1.5)
    np.testing.assert_allclose(pose[[0, 1, 3]], [0.3, 0.0, 0.1], atol=1e-12)
    np.testing.assert_allclose(rate, 0.0, atol=1e-12)
    np.testing.assert_allclose(routed.target, [0.3, 0.0, 0.1], atol=1e-12)
    # re-targeted after the via point it goes on from its state there, in one piece
    later = routed.retarget(1.4, [0.32, 0.01, 0.1])
    np.testing.assert_allclose(later.evaluate(1.4)[0], routed.evaluate(1.4)[0], atol=1e-12)
    assert later.via_xy_yaw is None
    with pytest.raises(ValueError, match="t_via"):
        sw.through(1.1, via, 1.6, v_via, sw.target)


def test_keep_out_via_routes_only_a_path_through_the_band():
    stance = [0.0, 0.0, 0.0]
    assert keep_out_via([-0.12, 0.2], [0.25, 0.2], stance, 1.0, L, W) is None  # beside it
    np.testing.assert_allclose(keep_out_via([-0.12, 0.2], [0.2, 0.0], stance, 1.0, L, W), [L, W])
    # the right foot behind, in line: out by the back corner on its own side (y < 0)
    np.testing.assert_allclose(keep_out_via([-0.2, 0.0], [0.1, -0.2], stance, -1.0, L, W), [-L, -W])
    # the same geometry in a stance frame yawed by 90°: forward is +y there
    via = keep_out_via([-0.2, -0.12], [0.0, 0.2], [0.0, 0.0, math.pi / 2], 1.0, L, W)
    np.testing.assert_allclose(via, [-W, L], atol=1e-12)


@settings(max_examples=200, deadline=None)
@given(
    start=st.tuples(st.floats(-0.3, 0.3), st.floats(0.11, 0.4)),
    goal=st.tuples(st.floats(-0.3, 0.3), st.floats(-0.1, 0.4)),
    yaw=st.floats(-math.pi, math.pi),
    side=st.sampled_from([1.0, -1.0]),
)
def test_a_routed_path_stays_outside_the_band(start, goal, yaw, side):
    # start and goal given in the stance frame (forward, out); mapped to world
    stance = [0.3, -0.2, yaw]
    c, s = math.cos(yaw), math.sin(yaw)

    def world(p):
        u, w = p[0], side * p[1]
        return [stance[0] + c * u - s * w, stance[1] + s * u + c * w]

    if abs(goal[0]) < L and goal[1] < W:
        return  # a landing inside the band itself is no landing the recovery makes
    a, b = world(start), world(goal)
    via = keep_out_via(a, b, stance, side, L, W)
    legs = [(a, b)] if via is None else [(a, via), (via, b)]
    for p, q in legs:
        for lam in np.linspace(0.0, 1.0, 41):
            u, w = _local(np.asarray(p) + lam * (np.asarray(q) - np.asarray(p)), stance, side)
            assert not (abs(u) < L - 1e-9 and w < W - 1e-9), (start, goal, via)
    if via is not None:  # on a corner of the band
        u, w = _local(via, stance, side)
        assert abs(abs(u) - L) < 1e-9 and abs(w - W) < 1e-9


def _walking_planner(**gait_kwargs):
    gait = GaitConfig(single_support=0.45, double_support=0.04, **gait_kwargs)
    w = 0.5 * gait.step_width
    planner = GaitPlanner(gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], command=Command(0.25))
    return gait, planner


def _swinging(planner, into: float = 0.08) -> tuple[float, int]:
    t = planner.plan.t_lift[5] + into
    planner.update(t)
    return t, bisect.bisect_right(planner.plan.t_lift, t) - 1


def test_the_planner_routes_a_footstep_moved_in_line_around_the_stance_foot():
    for length, routed in ((0.0, False), (L, True)):
        _, planner = _walking_planner(keep_out_length=length)
        t, k = _swinging(planner)
        stance, landing = planner.plan.placements[k - 1], planner.plan.placements[k]
        out = 1.0 if landing.side == 0 else -1.0
        # in line with the stance foot, 0.18 m ahead of it
        dx = stance.x + 0.18 - landing.x
        dy = stance.y - landing.y
        planner.shift_footstep(k, dx, dy, t)
        plan = planner.replan(t)
        sw = plan.swings[k]
        assert (sw.via_xy_yaw is not None) is routed
        ts = np.linspace(t, plan.t_land[k], 60)
        band = [
            abs(u) < L and w < W
            for u, w in (_local(sw.evaluate(x)[0], stance.pose, out) for x in ts)
        ]
        assert any(band) is not routed  # a straight swing cuts through the stance leg
        np.testing.assert_allclose(sw.evaluate(plan.t_land[k])[0][:2], [stance.x + 0.18, stance.y])


def test_cross_over_landings_come_only_with_the_option_and_within_its_region():
    for cross in (False, True):
        gait, planner = _walking_planner(keep_out_length=L)
        cfg = RecoveryConfig(enabled=True, min_single_support=0.25, cross_over=cross)
        rec = RecoveryStepper(cfg, gait)
        t, k = _swinging(planner)
        stance = planner.plan.placements[k - 1]
        inward = -1.0 if planner.plan.placements[k].side == 0 else 1.0
        ref = planner.reference(t)
        # the DCM thrown toward the stance side, beyond what min_width lets the swing catch
        vel = ref.com_vel + gait.omega * np.array([0.05, 0.22 * inward])
        assert rec.update(planner, t, ref.com_pos, vel)
        landing = planner.plan.placements[k]
        ahead = landing.x - stance.x
        out = -inward * (landing.y - stance.y)
        if cross:
            assert out < cfg.min_width - 0.02  # in closer than min_width
            assert out >= cfg.cross_width - 1e-9
            assert abs(ahead) >= cfg.cross_clearance - 1e-9
            assert planner.plan.swings[k].via_xy_yaw is not None  # routed around the stance
        else:
            assert out >= cfg.min_width - 1e-9


def test_cross_over_settings_are_checked():
    with pytest.raises(ConfigError, match=r"recovery\.cross_width"):
        RecoveryConfig(cross_width=0.2)  # beyond min_width
    with pytest.raises(ConfigError, match=r"recovery\.cross_clearance"):
        RecoveryConfig(cross_clearance=0.3)  # beyond the reach
    with pytest.raises(ConfigError, match="keep_out_width"):
        GaitConfig(keep_out_width=0.3)
    assert dataclasses.replace(RecoveryConfig(), cross_width=-0.05).cross_width == -0.05


# ---------------------------------------------------------------------------- MuJoCo


def test_a_landing_across_the_stance_foot_catches_an_inward_push():
    # 14 N·s to the right in the first 0.1 s of a right-foot stance: quick-recovery's swinging
    # left foot can land no closer than min_width beside the right one and the robot falls;
    # cross-over lands it in front of the right foot, across its line, and walks on
    from lipgym.control import controller_preset
    from lipgym.robots import G1, load_model
    from lipgym.walk import WalkScenario, push_phase_time, simulate_walk

    robot = load_model(G1)
    for preset, falls in (("quick-recovery", True), ("cross-over", False)):
        cfg = controller_preset(preset)
        push = push_phase_time(cfg, 0.1, 5)
        scenario = WalkScenario(
            speed=0.25,
            duration=8.0,
            stand=1.0,
            push_impulse=14.0,
            push_dir="-90",
            push_time=push,
            record=True,
        )
        res = simulate_walk(scenario, robot, cfg)
        assert res.fell is falls, preset
        if not falls:
            feet = res.series["feet"]
            t = np.asarray(res.series["t"])
            after = (t > push) & (t < push + 0.6)
            gap = feet[after, 0, 1] - feet[after, 1, 1]  # planned left minus right foot y (m)
            assert gap.min() < 0.0  # the left foot is sent across the right foot's line
