"""``reset(options={"command": ...})``: 3 finite values within ``COMMAND_LIMITS``, or a ValueError
that names the option (no episode is run: every check is on a reset)."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import lipgym  # noqa: F401  (registers the ids)
from lipgym.envs import WalkEnvConfig
from lipgym.envs.command import COMMAND_LIMITS

OPTION = r'options\["command"\]'


@pytest.fixture(scope="module")
def env(robot):
    e = gym.make("lipgym/G1Walk-v0", robot=robot)
    # a valid first reset: Gymnasium's passive env checker (a gym.make wrapper) keeps the first
    # reset's result for its first-step check and fails at the first step if that reset raised
    e.reset(seed=0)
    yield e
    e.close()


@pytest.mark.parametrize(
    "command",
    [(0.2, 0), (0.2,), (), (0.2, 0.0, 0.0, 0.0), [[0.2, 0.0, 0.0]], 0.2, None, "fast"],
    ids=["2 values", "1 value", "empty", "4 values", "nested", "scalar", "None", "string"],
)
def test_wrong_shape_names_the_option_and_the_shape(env, command):
    with pytest.raises(ValueError, match=OPTION) as err:
        env.reset(seed=0, options={"command": command})
    msg = str(err.value)
    assert "3 values" in msg
    assert "vx m/s" in msg and "vy m/s" in msg and "rad/s" in msg


@pytest.mark.parametrize(
    ("command", "name"),
    [
        ((5.0, 0.0, 0.0), "vx"),
        ((-1.2, 0.0, 0.0), "vx"),
        ((0.2, 0.8, 0.0), "vy"),
        ((0.2, -0.6, 0.0), "vy"),
        ((0.2, 0.0, 2.0), "yaw_rate"),
        ((0.2, 0.0, -1.6), "yaw_rate"),
    ],
)
def test_out_of_range_names_the_component_and_the_allowed_range(env, command, name):
    lo, hi = COMMAND_LIMITS[name]
    with pytest.raises(ValueError, match=OPTION) as err:
        env.reset(seed=0, options={"command": command})
    msg = str(err.value)
    assert name in msg
    assert f"[{lo:g}, {hi:g}]" in msg


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", [0, 1, 2])
def test_non_finite_is_rejected(env, bad, index):
    command = [0.2, 0.0, 0.0]
    command[index] = bad
    with pytest.raises(ValueError, match=OPTION) as err:
        env.reset(seed=0, options={"command": tuple(command)})
    assert list(COMMAND_LIMITS)[index] in str(err.value)


def test_limits_are_accepted_and_the_env_still_resets_after_a_rejection(env):
    with pytest.raises(ValueError, match=OPTION):
        env.reset(seed=0, options={"command": (5.0, 0.0, 0.0)})
    edge = tuple(COMMAND_LIMITS[k][i] for k, i in (("vx", 1), ("vy", 0), ("yaw_rate", 1)))
    obs, info = env.reset(seed=0, options={"command": np.array(edge)})
    np.testing.assert_array_equal(info["command"], edge)
    assert env.observation_space.contains(obs)
    _, _, _, _, info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    np.testing.assert_array_equal(info["command"], edge)


def test_command_limits_are_the_config_bounds():
    """The config's sampling ranges are validated against the same limits."""
    assert set(COMMAND_LIMITS) == {"vx", "vy", "yaw_rate"}
    for name, (lo, hi) in COMMAND_LIMITS.items():
        assert lo < 0.0 < hi
        WalkEnvConfig(**{f"{name}_range": (lo, hi)})  # the limits themselves are allowed
        with pytest.raises(ValueError, match=f"{name}_range"):
            WalkEnvConfig(**{f"{name}_range": (lo, hi + 0.1)})
        with pytest.raises(ValueError, match=f"{name}_range"):
            WalkEnvConfig(**{f"{name}_range": (lo - 0.1, hi)})
