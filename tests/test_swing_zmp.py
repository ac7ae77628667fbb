"""The swinging leg's ZMP term (eq. 19 with the swing foot's acceleration) and its gain."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from lipgym.gait import Command, GaitConfig, GaitPlanner, SwingTrajectory
from lipgym.gait.swing_zmp import swing_zmp_term
from lipgym.robots import G1, leg_body_ids, load_model, swing_zmp_gain

LEFT_FOOT = np.array([0.035, 0.1, 0.0])
RIGHT_FOOT = np.array([0.035, -0.1, 0.0])
K = 0.006


def _accel(sw: SwingTrajectory, t: float) -> np.ndarray:
    return sw.state(t)[2][:2]


def test_term_is_gain_times_swing_foot_acceleration():
    a = SwingTrajectory.between([0.0, 0.1, 0.0], [0.3, 0.12, 0.1], 1.0, 1.4, 0.05)
    b = SwingTrajectory.between([0.0, -0.1, 0.0], [0.5, -0.1, 0.0], 1.6, 2.0, 0.05)
    b = b.through(1.7, [0.25, -0.02, 0.0], 1.8, [1.2, 0.0, 0.0], [0.5, -0.1, 0.0])
    tx, ty = swing_zmp_term([None, a, b], 0.5, K)
    for t in np.linspace(0.5, 2.5, 401):
        want = np.zeros(2)
        for sw in (a, b):
            if sw.t_lift <= t < sw.t_land:
                want = K * _accel(sw, t)
        assert np.allclose([tx(t), ty(t)], want, atol=1e-12), t
    assert np.max(np.abs([tx(t) for t in np.linspace(1.0, 1.4, 41)])) > 0.01


def test_term_from_inside_a_swing_and_after_it():
    a = SwingTrajectory.between([0.0, 0.1, 0.0], [0.3, 0.1, 0.0], 1.0, 1.4, 0.05)
    tx, ty = swing_zmp_term([a], 1.23, K)
    for t in np.linspace(1.23, 1.39, 17):
        assert tx(t) == pytest.approx(K * _accel(a, t)[0], abs=1e-12)
    assert tx(1.5) == 0.0 and ty(1.5) == 0.0
    later_x, _ = swing_zmp_term([a], 1.4, K)  # the swing landed: nothing left
    assert later_x(1.4) == 0.0 and later_x(3.0) == 0.0


def test_overlapping_swings_are_rejected():
    a = SwingTrajectory.between([0.0, 0.1, 0.0], [0.3, 0.1, 0.0], 1.0, 1.4, 0.05)
    b = SwingTrajectory.between([0.0, -0.1, 0.0], [0.3, -0.1, 0.0], 1.3, 1.7, 0.05)
    with pytest.raises(ValueError, match="overlap"):
        swing_zmp_term([a, b], 0.0, K)


def _planner(gain: float, command: Command) -> GaitPlanner:
    cfg = dataclasses.replace(GaitConfig(), swing_zmp_gain=gain)
    return GaitPlanner(cfg, LEFT_FOOT, RIGHT_FOOT, np.array([0.035, 0.0]), command=command)


def test_compensated_plan_drives_the_lip_with_the_reference_less_the_term():
    gp = _planner(K, Command(0.4))
    t = 0.0
    while t < 3.0:  # walk the planner into its steady gait, replanning as a controller would
        gp.update(t)
        t = round(t + 0.01, 10)
    plan = gp.plan
    om = plan.com[0].omega
    tx, ty = swing_zmp_term(plan.swings, plan.t_start, K)
    worst = 0.0
    for s in np.linspace(plan.t_start, plan.t_start + 2.0, 301):
        r = plan.reference(float(s))
        lip_zmp = r.com_pos - r.com_acc / om**2
        want = r.zmp - np.array([tx(s), ty(s)])
        assert np.allclose(lip_zmp, want, atol=1e-9), s
        worst = max(worst, float(np.max(np.abs(r.zmp - lip_zmp))))
        # x_u* of the footsteps' ZMP alone = the plan's DCM + the term's divergent share
        assert np.allclose(
            r.dcm + plan.swing_divergent(float(s)),
            [
                plan.com[0].divergent(s) + plan.swing_term[0].divergent(s),
                plan.com[1].divergent(s) + plan.swing_term[1].divergent(s),
            ],
            atol=1e-12,
        )
    assert worst > 0.02  # at 0.5 m/s the swing moves the LIP's ZMP by centimetres


def test_zero_gain_is_the_plain_lip_plan():
    plain = _planner(0.0, Command(0.3))
    assert plain.plan.swing_term is None
    assert np.array_equal(plain.plan.swing_divergent(1.0), np.zeros(2))
    fresh = GaitPlanner(
        GaitConfig(), LEFT_FOOT, RIGHT_FOOT, np.array([0.035, 0.0]), command=Command(0.3)
    )
    for s in np.linspace(0.0, 4.0, 81):
        a, b = plain.plan.reference(float(s)), fresh.plan.reference(float(s))
        assert np.array_equal(a.com_pos, b.com_pos) and np.array_equal(a.zmp, b.zmp)


def test_compensated_plan_starts_at_the_state_and_stays_c1_across_replans():
    gp = _planner(K, Command(0.4))
    t = 0.0
    while t < 4.0:
        old = gp.plan
        if gp.update(t):
            for axis in (0, 1):
                a, b = old.com[axis].state(t), gp.plan.com[axis].state(t)
                assert abs(a[0] - b[0]) < 1e-12 and abs(a[1] - b[1]) < 1e-9
        t = round(t + 0.01, 10)


def test_gain_out_of_range_is_rejected():
    with pytest.raises(ValueError, match="swing_zmp_gain"):
        GaitConfig(swing_zmp_gain=-0.001)
    with pytest.raises(ValueError, match="swing_zmp_gain"):
        GaitConfig(swing_zmp_gain=0.2)


def test_g1_gain_from_its_leg_masses():
    robot = load_model(G1)
    ids = leg_body_ids(robot, robot.left)
    names = [robot.model.body(i).name for i in ids]
    assert names[0] == "left_hip_pitch_link" and names[-1] == "left_ankle_roll_link"
    assert 7.0 < robot.model.body_mass[ids].sum() < 7.4  # kg, one leg of the G1
    k = swing_zmp_gain(robot)
    assert 0.003 < k < 0.0045  # s²: 5 cm of ZMP per 14 m/s² of swing-foot acceleration
    # twice as heavy legs: the numerator doubles, the robot's mass grows by the legs' mass
    legs = np.concatenate([leg_body_ids(robot, leg) for leg in robot.legs])
    m_legs = float(robot.model.body_mass[legs].sum())
    m0 = robot.mass
    robot.model.body_mass[legs] *= 2.0
    robot.model.body_subtreemass[robot.pelvis_id] += m_legs
    try:
        heavy = swing_zmp_gain(robot)
    finally:
        robot.model.body_mass[legs] /= 2.0
        robot.model.body_subtreemass[robot.pelvis_id] -= m_legs
    # the CoM height h also drops with heavier legs, so only the order is exact
    assert heavy > 1.5 * k * m0 / (m0 + m_legs)
