"""The plan-only controller really walks the G1 in MuJoCo (short runs), and the walk CLI."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

from lipgym.control import AnalyticalController, com_state
from lipgym.gait import Command
from lipgym.metrics import path_length
from lipgym.robots import reset_to_crouch
from lipgym.walk import WalkScenario, main, simulate_walk


def test_walks_5_s_without_falling(robot):
    res = simulate_walk(WalkScenario(speed=0.25, duration=5.0, stand=0.5, seed=3), robot)
    assert not res.fell
    assert res.steps >= 5
    assert res.distance_m > 0.8  # ≈ 0.25 m/s over the ~4 s after the start transfer
    assert res.com_rms_m < 0.03
    assert res.zmp_outside_fraction < 0.05
    assert res.max_torque_ratio < 1.0


def test_start_and_stop_to_standing(robot):
    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    data.ctrl[:] = robot.crouch_ctrl
    for _ in range(150):
        mujoco.mj_step(model, data)
    ctl = AnalyticalController(robot)
    ctl.reset(data, Command(0.2))
    ref0 = ctl.planner.reference(0.0)
    com0, vel0 = com_state(model, data, robot)
    # the plan starts exactly at the measured CoM state (eq. 18 and the boundedness constraint)
    np.testing.assert_allclose(ref0.com_pos, com0[:2], atol=1e-12)
    np.testing.assert_allclose(ref0.com_vel, vel0[:2], atol=1e-9)
    stopped = False
    while ctl.time(data) < 6.0:
        if not stopped and ctl.time(data) >= 3.0:
            ctl.stop(data)
            stopped = True
        out = ctl.step(data)
        assert np.all(np.isfinite(out.ctrl))
        data.ctrl[:] = out.ctrl
        for _ in range(ctl.substeps):
            mujoco.mj_step(model, data)
    ref = ctl.planner.reference(ctl.time(data))
    assert ref.phase == "stand"
    com = data.subtree_com[robot.pelvis_id]
    mid = ref.feet[:, :2].mean(axis=0)
    assert np.hypot(*(com[:2] - mid)) < 0.03  # standing between the feet
    assert np.linalg.norm(data.qvel[:3]) < 0.05  # at rest
    d = ref.feet[0, :2] - ref.feet[1, :2]
    yaw = ref.feet[0, 3]
    assert abs(np.cos(yaw) * d[0] + np.sin(yaw) * d[1]) < 1e-9  # side by side: no fore-aft gap


def test_cli_writes_metrics_and_plot(tmp_path):
    out = tmp_path / "m.json"
    png = tmp_path / "walk.png"
    main(
        [
            "--speed",
            "0.2",
            "--duration",
            "2",
            "--stand",
            "0.5",
            "--json",
            str(out),
            "--plot",
            str(png),
        ]
    )
    metrics = json.loads(out.read_text())
    for key in (
        "distance_m",
        "mean_speed_mps",
        "fell",
        "fall_time_s",
        "duration_s",
        "com_rms_m",
        "zmp_rms_m",
        "zmp_outside_fraction",
        "max_torque_ratio",
    ):
        assert key in metrics
    assert metrics["fell"] is False and metrics["fall_time_s"] is None
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_path_length_ignores_sway():
    t = np.linspace(0, 10, 1001)
    pts = np.column_stack([0.25 * t, 0.05 * np.sin(2 * np.pi * t / 1.6)])
    assert path_length(pts, 160) == pytest.approx(2.5, rel=0.03)


def test_path_length_still_importable_from_walk():
    import lipgym.walk

    assert lipgym.walk.path_length is path_length


def test_bad_scenario():
    with pytest.raises(ValueError, match="push_dir"):
        WalkScenario(push_dir="z")
    with pytest.raises(ValueError, match="push_impulse"):
        WalkScenario(push_impulse=-1.0)


def test_cli_video(tmp_path, monkeypatch):
    monkeypatch.setenv("MUJOCO_GL", "egl")
    mp4 = tmp_path / "walk.mp4"
    main(["--speed", "0.2", "--duration", "0.5", "--stand", "0.0", "--video", str(mp4)])
    data = mp4.read_bytes()
    assert len(data) > 1000 and data[4:8] == b"ftyp"  # an mp4 container


def test_ik_every_extrapolates_the_joint_targets_between_solves(robot):
    """``ik_every = 2``: every other tick reuses the last IK solution, its joint targets moved
    on by the IK velocities over the elapsed time; a batch of robots refuses it."""
    from lipgym.control import ControllerConfig
    from lipgym.control.batch_controller import BatchAnalyticalController
    from lipgym.errors import ConfigError

    model = robot.model
    data = mujoco.MjData(model)
    reset_to_crouch(model, data, robot)
    data.ctrl[:] = robot.crouch_ctrl
    for _ in range(150):
        mujoco.mj_step(model, data)
    ctl = AnalyticalController(robot, ControllerConfig(ik_every=2))
    ctl.reset(data, Command(0.2))
    outs = []
    for _ in range(7):
        outs.append(ctl.step(data))
        data.ctrl[:] = outs[-1].ctrl
        for _ in range(ctl.substeps):
            mujoco.mj_step(model, data)
    for k in (0, 2, 4):
        # no solve on the tick after a solve: the same solution is reported
        np.testing.assert_array_equal(outs[k + 1].ik.qpos, outs[k].ik.qpos)
        assert not np.array_equal(outs[k + 2].ik.qpos, outs[k].ik.qpos)
        q = outs[k].ik.leg_qpos
        stab = outs[k + 1].stab
        q_next = outs[k + 1].q_des.copy()
        q_next[[4, 5, 10, 11]] -= stab.ankle_offsets.ravel()
        q_next[[0, 1, 6, 7]] -= stab.hip_offsets.ravel()
        assert not np.allclose(q_next, q)  # moved on by q̇ dt
        assert np.all(np.isfinite(outs[k + 1].ctrl))
    with pytest.raises(ConfigError, match="ik_every"):
        BatchAnalyticalController(robot, ControllerConfig(ik_every=2), 2)
