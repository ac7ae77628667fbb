"""Contact and CoM sensing on the G1 in real MuJoCo simulation."""

from __future__ import annotations

import copy
import pickle

import mujoco
import numpy as np
import pytest

from lipgym.control import (
    BatchContactMeasurement,
    ContactMeasurement,
    com_state,
    com_state_batch,
    measure_contacts,
    measure_contacts_batch,
)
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


# ---------------------------------------------------------------------------- batches of robots
FIELDS = (
    "force",
    "fz",
    "cop",
    "loaded",
    "sole_centre",
    "wrench_force",
    "wrench_torque",
    "total_force",
    "total_fz",
    "zmp",
    "n_contacts",
    "n_foot_contacts",
    "non_foot_contact",
)


def _bits(value) -> bytes:
    return np.asarray(value).tobytes()


def _assert_batch_is_singles(models, datas, robot, batch: BatchContactMeasurement) -> None:
    """Every field of robot i of ``batch`` is bit for bit its own single measurement."""
    for i, (model, data) in enumerate(zip(models, datas, strict=True)):
        single = measure_contacts(model, data, robot)
        for name in FIELDS:
            want = np.asarray(getattr(single, name))
            got = getattr(batch, name)[i]
            assert got.shape == want.shape, name
            assert _bits(got.astype(want.dtype)) == _bits(want), (i, name)


@pytest.fixture(scope="module")
def four(robot, standing):
    """Four robots, each with its own (perturbed) model: on both feet, on the left foot, in the
    air, and lying on its front (hands, knees and torso on the floor)."""
    base = robot.model
    models = [copy.deepcopy(base) for _ in range(4)]
    models[1].geom_friction[:, 0] *= 0.7
    models[2].body_mass[robot.pelvis_id] *= 1.1
    models[3].geom_friction[:, 0] *= 1.3
    datas = []
    for k, model in enumerate(models):
        data = mujoco.MjData(model)
        if k <= 1:
            data.qpos[:] = standing.qpos
            data.qvel[:] = standing.qvel
        else:
            reset_to_crouch(model, data, robot)
        if k == 1:  # the right leg abducted: its foot leaves the floor
            data.qpos[model.joint("right_hip_roll_joint").qposadr[0]] -= 0.2
        elif k == 2:
            data.qpos[2] += 1.0
        elif k == 3:
            data.qpos[2] = 0.12
            data.qpos[3:7] = (np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0)
        mujoco.mj_forward(model, data)
        datas.append(data)
    return models, datas


def test_batch_of_different_robots_is_their_single_measurements(robot, four):
    models, datas = four
    batch = measure_contacts_batch(models, datas, robot)
    assert batch.n_foot_contacts.tolist() == [[4, 4], [4, 0], [0, 0], [2, 2]]
    assert batch.loaded[:3].tolist() == [[True, True], [True, False], [False, False]]
    assert batch.non_foot_contact.tolist() == [False, False, False, True]
    assert batch.n_contacts[2] == 0 and batch.n_contacts[3] > 16
    assert np.isnan(batch.zmp[2]).all() and np.isnan(batch.cop[1:3]).any()
    _assert_batch_is_singles(models, datas, robot, batch)
    # any order, any company: the same bits per robot
    order = [3, 1, 0, 2, 1]
    again = measure_contacts_batch([models[i] for i in order], [datas[i] for i in order], robot)
    for name in FIELDS:
        assert _bits(getattr(again, name)) == _bits(getattr(batch, name)[order]), name


def test_batch_with_reversed_and_self_contacts(robot, four):
    """A contact listed robot-first (force sign flipped) and a robot self-contact (ignored) in a
    batch with the others."""
    models, datas = four
    odd = copy.copy(datas[0])
    con = odd.contact
    con.geom[0] = con.geom[0, ::-1].copy()
    con.frame[0] *= -1.0
    con.geom[-1] = (robot.legs[0].contact_geom_ids[0], robot.legs[1].contact_geom_ids[0])
    models5, datas5 = [*models, models[0]], [*datas, odd]
    batch = measure_contacts_batch(models5, datas5, robot)
    assert batch.n_contacts[4] == batch.n_contacts[0] - 1
    _assert_batch_is_singles(models5, datas5, robot, batch)


def test_batch_shapes_and_reuse(robot, four):
    models, datas = four
    out = BatchContactMeasurement(4)
    assert measure_contacts_batch(models, datas, robot, out) is out
    first = {name: getattr(out, name).copy() for name in FIELDS}
    assert measure_contacts_batch(models, datas, robot, out) is out
    shapes = {
        "force": (4, 2, 3),
        "fz": (4, 2),
        "cop": (4, 2, 3),
        "loaded": (4, 2),
        "sole_centre": (4, 2, 3),
        "wrench_force": (4, 2, 3),
        "wrench_torque": (4, 2, 3),
        "total_force": (4, 3),
        "total_fz": (4,),
        "zmp": (4, 2),
        "n_contacts": (4,),
        "n_foot_contacts": (4, 2),
        "non_foot_contact": (4,),
    }
    for name, shape in shapes.items():
        assert getattr(out, name).shape == shape, name
        assert _bits(getattr(out, name)) == _bits(first[name]), name
    com, vel = com_state_batch(models, datas, robot)
    assert com.shape == vel.shape == (4, 3)
    for i in range(4):
        c1, v1 = com_state(models[i], datas[i], robot)
        assert _bits(com[i]) == _bits(c1) and _bits(vel[i]) == _bits(v1)


def test_batch_bad_input(robot, four):
    models, datas = four
    with pytest.raises(ValueError, match="3 models for 4 datas"):
        measure_contacts_batch(models[:3], datas, robot)
    with pytest.raises(ValueError, match="out holds 2 robots, got 4"):
        measure_contacts_batch(models, datas, robot, BatchContactMeasurement(2))
    with pytest.raises(ValueError, match="n >= 1"):
        BatchContactMeasurement(0)
    with pytest.raises(ValueError, match="3 models for 4 datas"):
        com_state_batch(models[:3], datas, robot)
    other = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><geom type='plane' size='1 1 1'/></worldbody></mujoco>"
    )
    with pytest.raises(ValueError, match="bodies"):
        measure_contacts_batch([*models[:3], other], [*datas[:3], mujoco.MjData(other)], robot)
    with pytest.raises(AttributeError):
        BatchContactMeasurement(4).zmp = np.zeros((4, 2))  # refilled in place, not reassigned


def test_copied_batch_is_refilled(robot, four):
    models, datas = four
    batch = measure_contacts_batch(models, datas, robot)
    for twin in (copy.deepcopy(batch), pickle.loads(pickle.dumps(batch))):
        assert _bits(twin.cop) == _bits(batch.cop)
        twin.force[:] = 0.0
        twin.fz[:] = 0.0
        measure_contacts_batch(models, datas, robot, twin)
        for name in FIELDS:
            assert _bits(getattr(twin, name)) == _bits(getattr(batch, name)), name


def test_single_measurement_follows_reassigned_and_copied_arrays(robot, standing):
    out = ContactMeasurement()
    measure_contacts(robot.model, standing, robot, out)
    zmp = out.zmp.copy()
    out.zmp = np.zeros(2)  # a new array: refilled on the next call
    measure_contacts(robot.model, standing, robot, out)
    np.testing.assert_array_equal(out.zmp, zmp)
    twin = copy.deepcopy(out)
    twin.fz[:] = 0.0
    measure_contacts(robot.model, standing, robot, twin)
    np.testing.assert_array_equal(twin.fz, out.fz)
    assert twin.zmp is not out.zmp
