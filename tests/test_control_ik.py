"""Whole-body IK on the G1: fixed point, convergence along trajectories, velocities, limits."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lipgym.control import IKConfig, WholeBodyIK
from lipgym.robots import LoadedRobot


def _rz(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _targets(base, s: float):
    """The crouch task values ``base`` moved by the fraction s ∈ [0, 1] of: CoM 3 cm forward and
    3 cm sideways, left foot 10 cm forward, 4 cm up and yawed 0.2 rad."""
    com0, pelvis0, feet0, rot0 = base
    com = com0 + s * np.array([0.03, 0.03, 0.0])
    feet = feet0.copy()
    feet[0] += s * np.array([0.10, 0.0, 0.04])
    rot = rot0.copy()
    rot[0] = _rz(0.2 * s) @ rot0[0]
    return com, pelvis0, feet, rot


@pytest.fixture(scope="module")
def crouch(robot):
    """Task values of the crouch: com, pelvis_rot, foot_pos, foot_rot."""
    return WholeBodyIK(robot).task_values()


@pytest.fixture
def ik(robot) -> WholeBodyIK:
    return WholeBodyIK(robot)


def _independent_task_values(robot: LoadedRobot, qpos: np.ndarray):
    data = mujoco.MjData(robot.model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(robot.model, data)
    mujoco.mj_comPos(robot.model, data)
    feet = [leg.foot_body_id for leg in robot.legs]
    return (
        data.subtree_com[robot.pelvis_id].copy(),
        data.xmat[robot.pelvis_id].reshape(3, 3).copy(),
        data.xpos[feet].copy(),
        data.xmat[feet].reshape(2, 3, 3).copy(),
    )


def _rot_angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arccos(np.clip((np.trace(a @ b.T) - 1.0) / 2.0, -1.0, 1.0)))


def test_crouch_targets_are_a_fixed_point(robot, ik, crouch):
    res = ik.solve(*crouch)
    assert res.iterations == 0 and res.converged and res.clipped == 0
    np.testing.assert_array_equal(res.qpos, robot.crouch_qpos)
    np.testing.assert_array_equal(res.leg_qpos, robot.crouch_qpos[robot.leg_qpos_adr])
    assert max(res.com_error, res.pelvis_error, *res.foot_pos_error, *res.foot_rot_error) < 1e-12


@pytest.mark.parametrize("extrapolate", [True, False])
def test_moved_targets_converge_along_a_trajectory(robot, crouch, extrapolate):
    ik = WholeBodyIK(robot, IKConfig(extrapolate=extrapolate))
    for s in np.linspace(0.0, 1.0, 21)[1:]:
        res = ik.solve(*_targets(crouch, s))
        assert res.iterations <= 3
    for _ in range(2):
        res = ik.solve(*_targets(crouch, 1.0))
    assert res.converged and res.clipped == 0
    com, pelvis, feet, rot = _targets(crouch, 1.0)
    c, p, f, r = _independent_task_values(robot, res.qpos)
    assert np.linalg.norm(c - com) < 1e-5
    assert np.linalg.norm(f - feet, axis=1).max() < 1e-5
    assert _rot_angle(p, pelvis) < 1e-4
    assert max(_rot_angle(r[k], rot[k]) for k in range(2)) < 1e-4
    # arms and waist untouched, legs inside their ranges
    other = np.setdiff1d(np.arange(7, robot.model.nq), robot.leg_qpos_adr)
    np.testing.assert_array_equal(res.qpos[other], robot.crouch_qpos[other])
    jnt = np.concatenate([leg.joint_ids for leg in robot.legs])
    rng = robot.model.jnt_range[jnt]
    assert np.all((res.leg_qpos >= rng[:, 0]) & (res.leg_qpos <= rng[:, 1]))
    # the moved leg did move, the other foot stayed where it was
    np.testing.assert_allclose(f[1], crouch[2][1], atol=1e-5)


def test_large_jump_converges_in_a_few_solves(ik, crouch):
    target = _targets(crouch, 1.0)
    res = ik.solve(*target)
    for _ in range(3):
        if res.converged:
            break
        res = ik.solve(*target)
    assert res.converged
    assert res.com_error < 1e-5 and res.foot_pos_error.max() < 1e-5
    assert res.pelvis_error < 1e-4 and res.foot_rot_error.max() < 1e-4


def test_velocities_match_finite_difference(robot, ik, crouch):
    def traj(t: float):
        s = 0.5 - 0.5 * np.cos(np.pi * t)  # smooth 0 → 1 over t ∈ [0, 1]
        return _targets(crouch, s)

    def traj_rates(t: float):
        ds = 0.5 * np.pi * np.sin(np.pi * t)
        com_vel = ds * np.array([0.03, 0.03, 0.0])
        foot_vel = np.zeros((2, 3))
        foot_vel[0] = ds * np.array([0.10, 0.0, 0.04])
        foot_angvel = np.zeros((2, 3))
        foot_angvel[0, 2] = 0.2 * ds  # yaw about world z
        return com_vel, np.zeros(3), foot_vel, foot_angvel

    tight = WholeBodyIK(robot, IKConfig(tol=1e-11, max_iters=10))
    h = 1e-4
    for t in (0.3, 0.5, 0.8):
        for _ in range(3):
            tight.solve(*traj(t - h))
        q_minus = tight.solve(*traj(t - h)).leg_qpos
        q_plus = tight.solve(*traj(t + h)).leg_qpos
        res = tight.solve(*traj(t))
        assert res.converged
        qd = tight.velocities(*traj_rates(t))
        fd = (q_plus - q_minus) / (2 * h)
        assert np.abs(fd).max() > 0.05
        np.testing.assert_allclose(qd, fd, atol=1e-4 * np.abs(fd).max() + 1e-6)


def test_velocities_of_a_rigid_motion_leave_the_legs_still(ik, crouch):
    ik.solve(*_targets(crouch, 0.5))
    v = np.array([0.2, -0.1, 0.05])
    qd = ik.velocities(v, np.zeros(3), np.stack([v, v]), np.zeros((2, 3)))
    np.testing.assert_allclose(qd, 0.0, atol=1e-6)
    np.testing.assert_allclose(ik.base_velocity[:3], v, atol=1e-6)


def test_unreachable_target_stays_inside_joint_limits(robot, ik, crouch):
    com, pelvis, feet, rot = crouch
    jnt = np.concatenate([leg.joint_ids for leg in robot.legs])
    rng = robot.model.jnt_range[jnt]
    for _ in range(10):  # CoM 20 cm higher: the legs cannot reach, the knees straighten
        res = ik.solve(com + np.array([0.0, 0.0, 0.2]), pelvis, feet, rot)
        assert not res.converged
        assert np.all((res.leg_qpos >= rng[:, 0]) & (res.leg_qpos <= rng[:, 1]))
        assert np.all(np.isfinite(res.qpos))
    knee = res.leg_qpos[[3, 9]]
    assert np.all(knee < 0.1)  # nearly straight
    assert 0.05 < res.com_error < 0.2


def test_reset_and_config_validation(robot, ik, crouch):
    ik.solve(*_targets(crouch, 0.5))
    ik.reset()
    np.testing.assert_array_equal(ik.data.qpos, robot.crouch_qpos)
    with pytest.raises(ValueError):
        ik.reset(np.zeros(3))
    with pytest.raises(ValueError):
        IKConfig(tol=0.0)
