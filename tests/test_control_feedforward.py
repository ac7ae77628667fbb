"""Static inverse dynamics feed-forward on the G1, checked against a standing simulation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lipgym.control import StaticFeedforward, WholeBodyIK, measure_contacts
from lipgym.control.feedforward import BatchStaticFeedforward
from lipgym.control.ik import BatchWholeBodyIK
from lipgym.robots import LoadedRobot, reset_to_crouch

SETTLE_S = 2.5  # the crouch sways ≈ 2 s on its ankles before it stands still


@pytest.fixture(scope="module")
def standing(robot: LoadedRobot) -> mujoco.MjData:
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    for _ in range(round(SETTLE_S / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)
    assert np.abs(data.qvel).max() < 5e-3
    return data


def _weight(robot: LoadedRobot) -> float:
    return robot.mass * -robot.model.opt.gravity[2]


def _balanced_forces(robot: LoadedRobot, data: mujoco.MjData):
    """Vertical forces at the two sole centres (plus a shared offset) carrying m·g, with their
    centre of pressure at the CoM ground projection: split by projecting the CoM on the line
    between the sole centres."""
    com = data.subtree_com[robot.pelvis_id]
    centres = np.array(
        [
            leg.sole.to_world(data.xpos[leg.foot_body_id], data.xmat[leg.foot_body_id])
            for leg in robot.legs
        ]
    )
    d = centres[0, :2] - centres[1, :2]
    alpha = float(np.clip(np.dot(com[:2] - centres[1, :2], d) / np.dot(d, d), 0.0, 1.0))
    points = centres.copy()
    points[:, :2] += com[:2] - (alpha * centres[0, :2] + (1 - alpha) * centres[1, :2])
    forces = np.zeros((2, 3))
    forces[:, 2] = (alpha * _weight(robot), (1 - alpha) * _weight(robot))
    return forces, points


def test_gravity_is_the_bias_at_rest(robot):
    ik = WholeBodyIK(robot)
    ff = StaticFeedforward(robot)
    ff.torques(ik.data, np.zeros((2, 3)), np.zeros((2, 3)))
    ref = mujoco.MjData(robot.model)
    ref.qpos[:] = robot.crouch_qpos
    mujoco.mj_forward(robot.model, ref)
    np.testing.assert_allclose(ff.gravity, ref.qfrc_bias, atol=1e-9)
    np.testing.assert_allclose(ff.generalized, ref.qfrc_bias, atol=1e-9)
    assert ff.base_residual[2] == pytest.approx(_weight(robot))


def test_balanced_forces_are_consistent_in_the_crouch(robot):
    ik = WholeBodyIK(robot)
    ff = StaticFeedforward(robot)
    forces, points = _balanced_forces(robot, ik.data)
    tau = ff.torques(ik.data, forces, points)
    assert tau.shape == (12,)
    assert np.abs(ff.base_residual[:3]).max() < 1.0
    assert np.abs(ff.base_residual[3:]).max() < 0.5
    np.testing.assert_allclose(tau[:6], tau[6:] * [1, -1, -1, 1, 1, -1], atol=0.1)  # mirrored
    # all the weight on the left foot at its sole centre: not balanced about the CoM
    unbalanced = np.zeros((2, 3))
    unbalanced[0, 2] = _weight(robot)
    ff.torques(ik.data, unbalanced, points)
    assert np.abs(ff.base_residual[3:]).max() > 10.0


def test_single_support_under_the_com_is_consistent(robot):
    ik = WholeBodyIK(robot)
    com, pelvis, feet, rot = ik.task_values()
    target = com.copy()
    # CoM over the inner half of the left sole (right over its centre needs the ankle roll beyond
    # its ±0.26 rad range with flat feet and an upright pelvis)
    target[:2] = robot.left.sole.to_world(feet[0], rot[0])[:2] - (0.0, 0.015)
    feet[1, 2] += 0.04  # right foot lifted
    for _ in range(4):
        res = ik.solve(target, pelvis, feet, rot)
    assert res.converged
    ff = StaticFeedforward(robot)
    forces = np.zeros((2, 3))
    forces[0, 2] = _weight(robot)
    points = np.zeros((2, 3))
    points[0] = (*ik.data.subtree_com[robot.pelvis_id][:2], 0.0)
    tau = ff.torques(ik.data, forces, points)  # the right (zero) force is skipped
    assert np.abs(ff.base_residual[:3]).max() < 1.0
    assert np.abs(ff.base_residual[3:]).max() < 0.5
    # the swing leg only holds its own weight
    assert np.abs(tau[6:]).max() < 10.0 < np.abs(tau[:6]).max()


def test_matches_the_standing_simulation(robot, standing):
    """The sim holds the crouch with the leg PD: its actuator torques are what the feed-forward
    should have provided. In the sim's (slightly sagged) pose, the balanced split reproduces them
    within 0.5 N·m, the measured foot wrenches within the joint frictionloss (0.3 N·m); at the
    nominal crouch the hips and knees are within a few N·m."""
    tau_sim = standing.qfrc_actuator[robot.leg_dof_adr]
    ff = StaticFeedforward(robot)
    ik = WholeBodyIK(robot)

    ik.reset(standing.qpos)
    forces, points = _balanced_forces(robot, ik.data)
    tau = ff.torques(ik.data, forces, points)
    np.testing.assert_allclose(tau, tau_sim, atol=0.5)

    meas = measure_contacts(robot.model, standing, robot)
    tau_meas = ff.torques(ik.data, meas.wrench_force, meas.sole_centre, meas.wrench_torque)
    np.testing.assert_allclose(tau_meas, tau_sim, atol=0.3)
    assert np.abs(ff.base_residual).max() < 0.5  # measured forces ≈ the weight, balanced

    ik.reset()
    forces, points = _balanced_forces(robot, ik.data)
    tau_nominal = ff.torques(ik.data, forces, points)
    hips_knees = [0, 1, 2, 3, 6, 7, 8, 9]
    np.testing.assert_allclose(tau_nominal[hips_knees], tau_sim[hips_knees], atol=3.0)


def test_rejects_moving_data(robot, standing):
    ff = StaticFeedforward(robot)
    data = mujoco.MjData(robot.model)
    data.qpos[:] = standing.qpos
    data.qvel[0] = 0.1
    mujoco.mj_forward(robot.model, data)
    with pytest.raises(ValueError):
        ff.torques(data, np.zeros((2, 3)), np.zeros((2, 3)))


def test_batch_equals_single_robots_bit_for_bit(robot):
    """Three robots in different poses and loads (double support, the right foot loaded with a
    contact torque, the left foot only) against three batch-of-one calls."""
    ik = BatchWholeBodyIK(robot, 3)
    com, pelvis, feet, rot = ik.task_values()
    com[1, :2] += (0.02, -0.03)
    feet[2, 1, 2] += 0.04  # robot 2: right foot lifted
    for _ in range(3):
        ik.solve(com, pelvis, feet, rot)
    rng = np.random.default_rng(0)
    forces = rng.normal(size=(3, 2, 3)) + (0.0, 0.0, 150.0)
    forces[2, 1] = 0.0  # skipped
    points = rng.normal(scale=0.05, size=(3, 2, 3))
    batch = BatchStaticFeedforward(robot, 3)
    for moments in (None, rng.normal(size=(3, 2, 3))):
        tau = batch.torques(ik.datas, forces, points, moments)
        assert tau.shape == (3, 12) and batch.base_residual.shape == (3, 6)
        for i, data in enumerate(ik.datas):
            ff = StaticFeedforward(robot)
            m = None if moments is None else moments[i]
            np.testing.assert_array_equal(tau[i], ff.torques(data, forces[i], points[i], m))
            np.testing.assert_array_equal(batch.generalized[i], ff.generalized)
            np.testing.assert_array_equal(batch.gravity[i], ff.gravity)
            np.testing.assert_array_equal(batch.base_residual[i], ff.base_residual)
    with pytest.raises(ValueError, match="forces"):
        batch.torques(ik.datas, forces[0], points)
    with pytest.raises(ValueError, match="points"):
        batch.torques(ik.datas, forces, points[:2])
    with pytest.raises(ValueError, match="moments"):
        batch.torques(ik.datas, forces, points, np.zeros((3, 3)))
    with pytest.raises(ValueError, match="datas"):
        batch.torques(ik.datas[:2], forces, points)
    with pytest.raises(ValueError, match="forces"):
        StaticFeedforward(robot).torques(ik.datas[0], forces, points[0])
