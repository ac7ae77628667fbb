"""Robots layer: locating the Menagerie, loading the G1, gains, crouch pose and a standing sim."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from lipgym.robots import (
    ENV_VAR,
    G1,
    PACKAGE_NAME,
    LoadedRobot,
    ModelNotFoundError,
    find_menagerie,
    foot_tilt,
    load_model,
    reset_to_crouch,
    sole_frame_from_spheres,
    solve_crouch,
)
from lipgym.robots import assets as assets_mod


@pytest.fixture
def crouch(robot: LoadedRobot) -> mujoco.MjData:
    data = mujoco.MjData(robot.model)
    reset_to_crouch(robot.model, data, robot)
    return data


# --- locator (no model needed) -------------------------------------------------------------------


def test_missing_package_and_env_gives_clear_error(monkeypatch, tmp_path):
    monkeypatch.delenv(ENV_VAR, raising=False)
    monkeypatch.setattr(assets_mod, "PACKAGE_MODULE", "lipgym_no_such_asset_package")
    assert assets_mod.package_menagerie_dir() is None
    with pytest.raises(ModelNotFoundError) as err:
        find_menagerie(required="unitree_g1/scene.xml")
    msg = str(err.value)
    assert PACKAGE_NAME in msg and ENV_VAR in msg and "unitree_g1/scene.xml" in msg
    assert "not installed" in msg
    assert isinstance(err.value, FileNotFoundError)
    with pytest.raises(ModelNotFoundError, match=PACKAGE_NAME):
        load_model(G1)


def test_env_var_and_explicit_path_take_precedence(monkeypatch, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    monkeypatch.setenv(ENV_VAR, str(empty))
    with pytest.raises(ModelNotFoundError, match=ENV_VAR):
        find_menagerie()
    fake = tmp_path / "menagerie"
    (fake / "unitree_g1").mkdir(parents=True)
    monkeypatch.setenv(ENV_VAR, str(fake))
    assert find_menagerie() == fake.resolve()
    with pytest.raises(ModelNotFoundError, match="explicit"):
        find_menagerie(empty)
    monkeypatch.delenv(ENV_VAR)
    assert find_menagerie(fake) == fake.resolve()


def test_sole_frame_from_spheres():
    pos = [[-0.05, 0.025, -0.03], [-0.05, -0.025, -0.03], [0.12, 0.03, -0.03], [0.12, -0.03, -0.03]]
    sole = sole_frame_from_spheres(pos, 0.005)
    np.testing.assert_allclose(sole.centre, [0.035, 0.0, -0.035])
    np.testing.assert_allclose(sole.size, [0.17, 0.06])
    with pytest.raises(ValueError):
        sole_frame_from_spheres([[0, 0, 0], [1, 0, 0], [0, 1, 0.1]], 0.005)


# --- model ---------------------------------------------------------------------------------------


def test_model_loads_and_ids_resolve(robot: LoadedRobot):
    m = robot.model
    assert m.opt.timestep == pytest.approx(0.002)
    assert robot.mass == pytest.approx(33.34, abs=0.05)
    assert m.geom_type[robot.floor_geom_id] == mujoco.mjtGeom.mjGEOM_PLANE
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, robot.pelvis_id) == "pelvis"
    for side, leg in enumerate(robot.legs):
        names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in leg.joint_ids]
        assert names == list(G1.leg_joints[side])
        np.testing.assert_array_equal(leg.qpos_adr, m.jnt_qposadr[leg.joint_ids])
        np.testing.assert_array_equal(leg.dof_adr, m.jnt_dofadr[leg.joint_ids])
        np.testing.assert_array_equal(m.actuator_trnid[leg.actuator_ids, 0], leg.joint_ids)
        foot = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, leg.foot_body_id)
        assert foot == G1.foot_bodies[side]
        assert leg.contact_geom_ids.size == 4
        assert np.all(m.geom_bodyid[leg.contact_geom_ids] == leg.foot_body_id)
        np.testing.assert_allclose(leg.sole.centre, [0.035, 0.0, -0.035], atol=1e-9)
        np.testing.assert_allclose(leg.sole.size, [0.17, 0.06], atol=1e-9)
        np.testing.assert_allclose(leg.torque_limits, G1.leg_torque_limits)
    # legs come first in qpos after the free joint, actuators in joint order
    np.testing.assert_array_equal(robot.leg_qpos_adr, np.arange(7, 19))
    np.testing.assert_array_equal(robot.leg_actuator_ids, np.arange(12))


def test_gains_applied_as_spec_says(robot: LoadedRobot):
    m = robot.model
    kp = np.array(G1.leg_kp * 2)
    kd = np.array(G1.leg_kd * 2)
    act = robot.leg_actuator_ids
    np.testing.assert_allclose(m.actuator_gainprm[act, 0], kp)
    np.testing.assert_allclose(m.actuator_biasprm[act, 1], -kp)
    np.testing.assert_allclose(m.actuator_biasprm[act, 2], -kd)
    np.testing.assert_allclose(-m.actuator_biasprm[act[[0, 3, 4]], 2], [30, 30, 15])
    assert np.all(m.dof_damping[robot.leg_dof_adr] == 0.0)
    # arms and waist keep the model's position gains (kp 500, kv from dampratio, no joint damping)
    others = np.setdiff1d(np.arange(m.nu), act)
    np.testing.assert_allclose(m.actuator_gainprm[others, 0], 500.0)
    assert np.all(m.actuator_biasprm[others, 2] < 0.0)
    assert np.all(m.dof_damping[robot.actuator_dof_adr[others]] == 0.0)
    # the joint torque is the drive's PD kp (ctrl - q) - kd qdot
    data = mujoco.MjData(m)
    reset_to_crouch(m, data, robot)
    data.qvel[robot.leg_dof_adr] = 0.1
    data.ctrl[act] += 0.01
    mujoco.mj_forward(m, data)
    np.testing.assert_allclose(data.actuator_force[act], kp * 0.01 - kd * 0.1, rtol=1e-9)
    np.testing.assert_allclose(data.qfrc_passive[robot.leg_dof_adr], 0.0, atol=1e-12)


def test_stored_crouch_matches_solve(robot: LoadedRobot):
    np.testing.assert_allclose(solve_crouch(robot), G1.crouch_leg_qpos, atol=1e-5)
    assert robot.crouch_pelvis_height == pytest.approx(G1.crouch_pelvis_height, abs=1e-3)


def _inside_convex(point: np.ndarray, pts: np.ndarray) -> bool:
    """Point strictly inside the convex hull of 2-D points (monotone chain)."""
    pts = sorted(map(tuple, pts))

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    hull: list = []
    for seq in (pts, pts[::-1]):
        part: list = []
        for p in seq:
            while len(part) >= 2 and cross(part[-2], part[-1], p) <= 0:
                part.pop()
            part.append(p)
        hull += part[:-1]
    return all(cross(hull[i], hull[(i + 1) % len(hull)], point) > 0 for i in range(len(hull)))


def test_crouch_pose(robot: LoadedRobot, crouch: mujoco.MjData):
    d = crouch
    assert 0.68 < d.qpos[2] < 0.72
    points = []
    for leg in robot.legs:
        p = leg.sole.points_world(d.xpos[leg.foot_body_id], d.xmat[leg.foot_body_id])
        assert np.all(np.abs(p[:, 2]) < 2e-3)
        roll, pitch = foot_tilt(d, leg)
        assert abs(roll) < 0.01 and abs(pitch) < 0.01
        points.append(p[:, :2])
    # contact spheres just touch the floor
    for g in np.concatenate([leg.contact_geom_ids for leg in robot.legs]):
        assert abs(d.geom_xpos[g, 2] - robot.model.geom_size[g, 0]) < 2e-3
    com = d.subtree_com[robot.pelvis_id]
    assert com[2] == pytest.approx(G1.com_height, abs=0.015)
    assert _inside_convex(com[:2], np.vstack(points))
    np.testing.assert_allclose(d.ctrl, robot.crouch_ctrl)


def test_crouch_noise_is_seeded_and_on_floor(robot: LoadedRobot):
    m = robot.model
    d1, d2 = mujoco.MjData(m), mujoco.MjData(m)
    reset_to_crouch(m, d1, robot, np.random.default_rng(3), noise=0.01)
    reset_to_crouch(m, d2, robot, np.random.default_rng(3), noise=0.01)
    np.testing.assert_array_equal(d1.qpos, d2.qpos)
    np.testing.assert_array_equal(d1.qvel, d2.qvel)
    assert not np.allclose(d1.qpos, robot.crouch_qpos)
    lowest = min(
        leg.sole.points_world(d1.xpos[leg.foot_body_id], d1.xmat[leg.foot_body_id])[:, 2].min()
        for leg in robot.legs
    )
    assert lowest == pytest.approx(0.0, abs=1e-9)


def test_standing_in_crouch_does_not_fall(robot: LoadedRobot, crouch: mujoco.MjData):
    m, d = robot.model, crouch
    h0 = d.qpos[2]
    heights = np.empty(round(2.0 / m.opt.timestep))
    for k in range(heights.size):
        mujoco.mj_step(m, d)
        heights[k] = d.qpos[2]
    assert np.all(np.abs(heights - h0) < 0.03)
    up = d.xmat[robot.pelvis_id].reshape(3, 3)[:, 2]
    assert up[2] > np.cos(0.1)
    # feet stayed flat on the floor
    for leg in robot.legs:
        roll, pitch = foot_tilt(d, leg)
        assert abs(roll) < 0.02 and abs(pitch) < 0.02


def test_floor_added_when_mjcf_has_none():
    bare = dataclasses.replace(G1, mjcf="unitree_g1/g1.xml")
    robot = load_model(bare)
    m = robot.model
    assert m.geom_type[robot.floor_geom_id] == mujoco.mjtGeom.mjGEOM_PLANE
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, robot.floor_geom_id) == "floor"
    d = mujoco.MjData(m)
    reset_to_crouch(m, d, robot)
    for _ in range(250):
        mujoco.mj_step(m, d)
    assert abs(d.qpos[2] - robot.crouch_pelvis_height) < 0.03
