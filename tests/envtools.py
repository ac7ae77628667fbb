"""Helpers shared by the environment tests."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np

from lipgym.envs import ENV_IDS

WALK, PUSH = ENV_IDS[:2]  # lipgym/G1Walk-v0, lipgym/G1WalkPush-v0 (the default preset)
TRACKING = (
    "com_tracking",
    "dcm_tracking",
    "zmp_tracking",
    "foot_placement",
    "velocity_tracking",
    "upright",
)
PENALTIES = ("action_magnitude", "action_rate", "torque")


def make(robot, env_id: str = WALK, **kwargs) -> gym.Env:
    """``gym.make`` reusing the loaded robot (the env copies its model; the robot is nominal)."""
    return gym.make(env_id, robot=robot, **kwargs)


def zeros(env: gym.Env) -> np.ndarray:
    return np.zeros(env.action_space.shape, dtype=np.float32)


def sim_state(data: mujoco.MjData) -> tuple:
    return (
        data.qpos.copy(),
        data.qvel.copy(),
        data.act.copy(),
        data.ctrl.copy(),
        data.qacc_warmstart.copy(),
        data.xfrc_applied.copy(),
        float(data.time),
    )


def assert_same_state(a: tuple, b: tuple) -> None:
    for x, y in zip(a[:-1], b[:-1], strict=True):
        np.testing.assert_array_equal(x, y)
    assert a[-1] == b[-1]
