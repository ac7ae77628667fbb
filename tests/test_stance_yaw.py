"""Stance-foot yaw feedback: a stance foot's yaw slip is turned back onto the plan's heading."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from lipgym.control import AnalyticalController, ControllerConfig, controller_preset
from lipgym.errors import ConfigError
from lipgym.gait import Command
from lipgym.robots import reset_to_crouch


def _walk_with_yaw_kick(robot, feedback: float, torque: float = 20.0, t_end: float = 6.0):
    """Walk 0.25 m/s on ``swing-zmp`` with ``stance_yaw_feedback``; a ``torque`` (N·m) about z
    at the pelvis over [2.0, 2.2) s. Returns (pelvis yaw − the plan's, per tick (rad), fell)."""
    cfg = dataclasses.replace(controller_preset("swing-zmp"), stance_yaw_feedback=feedback)
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    ctl = AnalyticalController(robot, cfg)
    ctl.reset(data, Command(0.25))
    errors = []
    while ctl.time(data) < t_end:
        out = ctl.step(data)
        data.ctrl[:] = out.ctrl
        t = ctl.time(data)
        for _ in range(ctl.substeps):
            data.xfrc_applied[robot.pelvis_id, 5] = torque if 2.0 <= t < 2.2 else 0.0
            mujoco.mj_step(model, data)
        m = data.xmat[robot.pelvis_id]
        errors.append(math.remainder(math.atan2(m[3], m[0]) - out.ref.pelvis_yaw, 2 * math.pi))
    return np.array(errors), bool(data.qpos[2] < 0.5)


def test_a_yaw_slip_stays_without_feedback_and_is_turned_back_with_it(robot):
    plain, fell = _walk_with_yaw_kick(robot, 0.0)
    assert not fell
    assert plain[200:240].max() > 0.1  # the kick turned the robot, stance foot and all
    assert abs(plain[-50:]).mean() > 0.08  # and nothing turns it back: the plan kept its heading
    fed, fell = _walk_with_yaw_kick(robot, 0.5)
    assert not fell
    assert fed[200:240].max() > 0.1
    assert abs(fed[-50:]).mean() < 0.04  # the hips turned it back within 4 s of walking


def test_no_feedback_without_error_or_load(robot):
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    ctl = AnalyticalController(
        robot, dataclasses.replace(controller_preset("swing-zmp"), stance_yaw_feedback=0.5)
    )
    ctl.reset(data, Command(0.0))
    ref, contacts, _, _ = ctl.observe(data)
    err = ctl._stance_yaw_error(data, ref, contacts)
    assert np.allclose(err, 0.0, atol=1e-6)  # the plan starts where the feet stand
    contacts.fz[:] = 0.0  # unloaded feet are not fed back
    data.qpos[3:7] = [math.cos(0.05), 0.0, 0.0, math.sin(0.05)]  # the robot turned by 0.1 rad
    mujoco.mj_kinematics(model, data)
    assert np.array_equal(ctl._stance_yaw_error(data, ref, contacts), np.zeros(2))
    contacts.fz[:] = 300.0
    assert np.allclose(ctl._stance_yaw_error(data, ref, contacts), 0.05, atol=1e-6)


@pytest.mark.parametrize("bad", [-0.1, 1.5, math.nan])
def test_feedback_share_out_of_range_is_rejected(bad):
    with pytest.raises(ConfigError, match="stance_yaw_feedback"):
        ControllerConfig(stance_yaw_feedback=bad)
