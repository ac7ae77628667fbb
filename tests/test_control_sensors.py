"""Contact and CoM sensing on the G1 in real MuJoCo simulation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lipgym.control import ContactMeasurement, com_state, measure_contacts
from lipgym.robots import LoadedRobot, reset_to_crouch

# Holding robot.crouch_ctrl, the G1 sways on its ankles (≈ 0.8 Hz, lightly damped) for ≈ 2 s after
# the reset: at 0.5 s the ZMP is still 1.4 cm off the CoM projection. 2.5 s leaves < 0.5 mm.
SETTLE_S = 2.5


def _settled(robot: LoadedRobot) -> mujoco.MjData:
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    for _ in range(round(SETTLE_S / model.opt.timestep)):
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)  # contacts, CoM and velocities of the current state
    return data


@pytest.fixture(scope="module")
def standing(robot: LoadedRobot) -> mujoco.MjData:
    return _settled(robot)


def test_static_double_stance_zmp_and_weight(robot, standing):
    meas = measure_contacts(robot.model, standing, robot)
    com, _ = com_state(robot.model, standing, robot)
    weight = robot.mass * -robot.model.opt.gravity[2]
    assert meas.n_contacts == 8 and meas.n_foot_contacts.tolist() == [4, 4]
    assert not meas.non_foot_contact
    assert meas.total_fz == pytest.approx(weight, rel=0.02)
    assert meas.fz.sum() == pytest.approx(meas.total_fz)
    np.testing.assert_allclose(meas.total_force, meas.force.sum(axis=0), atol=1e-9)
    assert np.linalg.norm(meas.zmp - com[:2]) < 5e-3
    assert meas.loaded.all()
    # both feet share the weight (symmetric crouch)
    assert meas.fz[0] == pytest.approx(meas.fz[1], rel=0.05)


def test_foot_cop_inside_sole_and_wrench_consistent(robot, standing):
    meas = measure_contacts(robot.model, standing, robot)
    for side, leg in enumerate(robot.legs):
        rot = standing.xmat[leg.foot_body_id].reshape(3, 3)
        pos = standing.xpos[leg.foot_body_id]
        np.testing.assert_allclose(meas.sole_centre[side], leg.sole.to_world(pos, rot), atol=1e-12)
        local = rot.T @ (meas.cop[side] - pos)
        assert np.all(np.abs(local[:2] - leg.sole.centre[:2]) <= leg.sole.half_size + 1e-9)
        assert meas.cop[side, 2] == 0.0
        # the horizontal torque about the sole centre is the one of the force at the CoP
        arm = meas.cop[side] - meas.sole_centre[side]
        expected = np.cross(arm, meas.wrench_force[side])
        np.testing.assert_allclose(meas.wrench_torque[side, :2], expected[:2], atol=2e-3)
    assert np.all(np.isfinite(meas.zmp))


def test_measurement_reused_in_place(robot, standing):
    out = ContactMeasurement()
    first = measure_contacts(robot.model, standing, robot, out)
    zmp = first.zmp.copy()
    second = measure_contacts(robot.model, standing, robot, out)
    assert first is out and second is out
    np.testing.assert_array_equal(second.zmp, zmp)


def test_subtree_com_of_pelvis_is_whole_robot(robot, standing):
    model = robot.model
    com, _ = com_state(model, standing, robot)
    manual = (model.body_mass[:, None] * standing.xipos).sum(axis=0) / model.body_mass.sum()
    np.testing.assert_allclose(com, manual, atol=1e-12)
    np.testing.assert_allclose(standing.subtree_com[0], com, atol=1e-12)  # world body: same


def test_com_velocity_at_rest_and_under_push(robot):
    model = robot.model
    data = _settled(robot)
    _, vel = com_state(model, data, robot)
    assert np.linalg.norm(vel) < 2e-3
    data.xfrc_applied[robot.pelvis_id, :3] = (40.0, -25.0, 0.0)
    coms, vels = [], []
    for _ in range(100):
        mujoco.mj_step(model, data)
        com, vel = com_state(model, data, robot)
        coms.append(com)
        vels.append(vel)
    coms, vels = np.array(coms), np.array(vels)
    assert np.abs(vels[-1, :2]).min() > 0.03  # it really moves
    # implicit Euler: q_{k+1} = q_k + dt·v_{k+1}, so the difference matches the later velocity
    fd = np.diff(coms, axis=0) / model.opt.timestep
    np.testing.assert_allclose(fd, vels[1:], atol=2e-4)


def test_lying_robot_is_non_foot_contact(robot):
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    data.qpos[2] = 0.3
    data.qpos[3:7] = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)  # pitched 90°: on its face
    for _ in range(500):
        mujoco.mj_step(model, data)
    meas = measure_contacts(model, data, robot)
    assert meas.non_foot_contact
    assert meas.n_contacts > 0
    assert meas.total_fz == pytest.approx(robot.mass * -model.opt.gravity[2], rel=0.05)


def test_in_the_air_nothing_loaded(robot):
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    data.qpos[2] += 1.0
    mujoco.mj_forward(model, data)
    meas = measure_contacts(model, data, robot)
    assert meas.n_contacts == 0 and not meas.non_foot_contact
    assert meas.total_fz == 0.0 and not meas.loaded.any()
    assert np.isnan(meas.zmp).all() and np.isnan(meas.cop).all()
    np.testing.assert_array_equal(meas.force, 0.0)


def test_sign_when_robot_geom_is_geom1(robot):
    """MuJoCo puts the floor plane first; a contact listed the other way round (geom1 = robot,
    normal pointing into the floor) must give the same force on the robot."""
    model = robot.model
    data = _settled(robot)
    ref = measure_contacts(model, data, robot)
    zmp, force = ref.zmp.copy(), ref.force.copy()
    con = data.contact
    n = data.ncon
    con.geom[:n] = con.geom[:n, ::-1].copy()
    con.geom1[:n], con.geom2[:n] = con.geom[:n, 0], con.geom[:n, 1]
    con.frame[:n] *= -1.0  # reversed axes: the same solver forces now act the other way
    flipped = measure_contacts(model, data, robot)
    np.testing.assert_allclose(flipped.force, force, atol=1e-9)
    np.testing.assert_allclose(flipped.zmp, zmp, atol=1e-12)
