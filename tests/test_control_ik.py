"""Whole-body IK on the G1: fixed point, convergence along trajectories, velocities, limits, and
the batched solver against single-robot solves."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lipgym.control import IKConfig, WholeBodyIK
from lipgym.control.ik import BatchIKResult, BatchWholeBodyIK, IKResult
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


# --- batched solver ---------------------------------------------------------------------------


def _rx(roll: float) -> np.ndarray:
    c, s = np.cos(roll), np.sin(roll)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _four_robots(crouch, tick: int):
    """Targets of 4 robots at ``tick``: 0 the crouch (a fixed point: no step), 1 moving along
    the trajectory (a step or two), 2 the whole move at once (several steps), 3 the right foot
    rolled 0.3 rad (the ankle roll at its limit: clipped, max_iters, not converged)."""
    com0, pelvis0, feet0, rot0 = crouch
    rolled = rot0.copy()
    rolled[1] = _rx(0.3) @ rot0[1]
    per_robot = [
        crouch,
        _targets(crouch, 0.05 * (tick + 1)),
        _targets(crouch, 1.0),
        (com0, pelvis0, feet0, rolled),
    ]
    return [np.stack([t[k] for t in per_robot]) for k in range(4)]


def _rates(tick: int) -> list[np.ndarray]:
    rng = np.random.default_rng(tick)
    return [rng.normal(size=(4, 3)), rng.normal(size=(4, 3))] + [
        rng.normal(size=(4, 2, 3)) for _ in range(2)
    ]


def _assert_same(batch: BatchIKResult, i: int, single: IKResult) -> None:
    row = IKResult.from_batch(batch, i)
    for name in IKResult.__dataclass_fields__:
        a, b = getattr(row, name), getattr(single, name)
        assert np.array_equal(a, b), (i, name, a, b)
        assert type(a) is type(b), (i, name)


@pytest.mark.parametrize("extrapolate", [True, False])
def test_batch_equals_single_robots_bit_for_bit(robot, crouch, extrapolate):
    cfg = IKConfig(extrapolate=extrapolate)
    batch = BatchWholeBodyIK(robot, 4, cfg)
    singles = [WholeBodyIK(robot, cfg) for _ in range(4)]
    seen_iters, seen_clipped = set(), False
    for tick in range(6):
        targets = _four_robots(crouch, tick)
        res = batch.solve(*targets)
        assert res.qpos.shape == (4, robot.model.nq) and res.leg_qpos.shape == (4, 12)
        assert res.iterations.shape == res.converged.shape == res.clipped.shape == (4,)
        assert res.foot_pos_error.shape == res.foot_rot_error.shape == (4, 2)
        rates = _rates(tick)
        qd = batch.velocities(*rates)
        assert qd.shape == (4, 12) and batch.base_velocity.shape == (4, 6)
        for i, ik in enumerate(singles):
            single = ik.solve(*(t[i] for t in targets))
            _assert_same(res, i, single)
            np.testing.assert_array_equal(batch.datas[i].qpos, ik.data.qpos)
            np.testing.assert_array_equal(qd[i], ik.velocities(*(r[i] for r in rates)))
            np.testing.assert_array_equal(batch.base_velocity[i], ik.base_velocity)
        seen_iters.update(res.iterations.tolist())
        seen_clipped |= bool(res.clipped[3] > 0)
        if tick == 0:
            assert res.iterations[0] == 0 and res.converged[0]  # converged before any step
            assert 0 < res.iterations[1] < res.iterations[2]
            assert res.iterations[3] == cfg.max_iters and not res.converged[3]
    assert seen_clipped and {0, cfg.max_iters} <= seen_iters
    # the task values agree too
    for a, b in zip(batch.task_values(), singles[3].task_values(), strict=True):
        np.testing.assert_array_equal(a[3], b)


def test_reset_mask_touches_only_the_masked_robots(robot, crouch):
    batch = BatchWholeBodyIK(robot, 4)
    singles = [WholeBodyIK(robot) for _ in range(4)]
    for tick in range(3):
        targets = _four_robots(crouch, tick)
        batch.solve(*targets)
        for i, ik in enumerate(singles):
            ik.solve(*(t[i] for t in targets))
    before = np.array([d.qpos for d in batch.datas])
    qpos = np.tile(robot.crouch_qpos, (4, 1))
    qpos[:, 2] -= 0.01  # a lower pelvis
    batch.reset(qpos, mask=np.array([True, False, True, False]))
    after = np.array([d.qpos for d in batch.datas])
    np.testing.assert_array_equal(after[[0, 2]], qpos[[0, 2]])
    np.testing.assert_array_equal(after[[1, 3]], before[[1, 3]])
    singles[0].reset(qpos[0])
    singles[2].reset(qpos[2])
    # the reset robots start afresh (no secant step), the others carry on
    targets = _four_robots(crouch, 3)
    res = batch.solve(*targets)
    for i, ik in enumerate(singles):
        _assert_same(res, i, ik.solve(*(t[i] for t in targets)))
    batch.reset()
    np.testing.assert_array_equal(np.array([d.qpos for d in batch.datas])[1], robot.crouch_qpos)


def test_bad_shapes_raise_naming_the_argument(robot, crouch):
    batch = BatchWholeBodyIK(robot, 2)
    com, pelvis, feet, rot = (np.stack([t, t]) for t in crouch)
    good = {"com": com, "pelvis_rot": pelvis, "foot_pos": feet, "foot_rot": rot}
    for name in good:
        bad = dict(good, **{name: good[name][0]})  # the single-robot shape
        with pytest.raises(ValueError, match=name):
            batch.solve(**bad)
    batch.solve(**good)
    vel = {
        "com_vel": np.zeros((2, 3)),
        "pelvis_angvel": np.zeros((2, 3)),
        "foot_vel": np.zeros((2, 2, 3)),
        "foot_angvel": np.zeros((2, 2, 3)),
    }
    for name in vel:
        with pytest.raises(ValueError, match=name):
            batch.velocities(**dict(vel, **{name: np.zeros((3, 3))}))
    with pytest.raises(ValueError, match="qpos"):
        batch.reset(robot.crouch_qpos)  # (nq,), not (2, nq)
    with pytest.raises(ValueError, match="mask"):
        batch.reset(mask=np.array([1, 0]))
    with pytest.raises(ValueError, match="mask"):
        batch.reset(mask=np.array([True]))
    with pytest.raises(ValueError, match="n must"):
        BatchWholeBodyIK(robot, 0)
    single = WholeBodyIK(robot)
    with pytest.raises(ValueError, match="foot_rot"):
        single.solve(crouch[0], crouch[1], crouch[2], crouch[3][0])
    with pytest.raises(ValueError, match="foot_vel"):
        single.velocities(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros((2, 3)))
