"""The Gymnasium environments' API: registration, overrides, the Gymnasium and SB3 checkers,
spaces and rendering. Behaviour: ``tests/test_env.py``; perturbations:
``tests/test_env_perturbations.py``."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from envtools import (
    PUSH,
    WALK,
    make,
    zeros,
)
from gymnasium.utils.env_checker import check_env
from gymnasium.utils.passive_env_checker import env_render_passive_checker
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import lipgym
from lipgym.envs import ENV_IDS, G1WalkEnv, WalkEnvConfig, make_config

# --- 1. registration and overrides ---------------------------------------------------------------


def test_registered_after_import_lipgym():
    assert lipgym.__version__
    for env_id in ENV_IDS:
        assert env_id in gym.registry
    env = gym.make(WALK)  # loads the G1 itself
    assert isinstance(env.unwrapped, G1WalkEnv)
    assert env.unwrapped.config == WalkEnvConfig()
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    env.close()


def test_push_variant_config(robot):
    cfg = make(robot, PUSH).unwrapped.config
    p = cfg.perturbation
    assert p.push and p.randomize and p.latency
    assert cfg.obs_noise == 1.0
    # a flat override merges into the registered perturbation instead of replacing it
    cfg = make(robot, PUSH, push_impulse_range=(5.0, 5.0)).unwrapped.config
    assert cfg.perturbation.push_impulse_range == (5.0, 5.0)
    assert cfg.perturbation.randomize and cfg.perturbation.latency
    assert not make(robot).unwrapped.config.perturbation.push


def test_make_in_fresh_interpreter():
    code = (
        "import sys, gymnasium as gym\n"
        "assert 'lipgym' not in sys.modules\n"
        "env = gym.make('lipgym:lipgym/G1Walk-v0', residual_scale=0.05)\n"
        "obs, info = env.reset(seed=0)\n"
        "env.action_space.seed(0)\n"
        "obs, r, term, trunc, info = env.step(env.action_space.sample())\n"
        "print(type(env.unwrapped).__name__, obs.shape[0], env.unwrapped.config.residual_scale,"
        " term)\n"
    )
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    res = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env
    )
    assert res.returncode == 0, res.stderr
    assert res.stdout.split() == ["G1WalkEnv", "72", "0.05", "False"]


def test_make_overrides_set_config_fields(robot):
    env = make(
        robot,
        residual_scale=0.05,
        push=True,
        alive=2.0,
        push_impulse_range=[3.0, 4.0],  # a list (JSON/CLI) becomes a tuple
        **{"reward.torque": 0.5, "perturbation.push_duration": 0.2},
    )
    cfg = env.unwrapped.config
    assert cfg.residual_scale == 0.05
    assert cfg.perturbation.push
    assert cfg.perturbation.push_impulse_range == (3.0, 4.0)
    assert cfg.perturbation.push_duration == 0.2
    assert cfg.reward.alive == 2.0
    assert cfg.reward.torque == 0.5
    assert cfg.reward.com_tracking == WalkEnvConfig().reward.com_tracking  # others untouched
    env.reset(seed=0)
    _, _, _, _, info = env.step(zeros(env))
    assert info["reward_terms"]["alive"] == 2.0


@pytest.mark.parametrize(
    ("key", "value", "named"),
    [
        ("bogus_option", 1, "bogus_option"),
        ("reward.nope", 1.0, "reward.nope"),
        ("residual_scale", 2.0, "residual_scale"),
        ("residual_scale", "big", "residual_scale"),
        ("alive", -1.0, "alive"),
        ("com_scale", 0.0, "com_scale"),
        ("push_impulse_range", (5.0, 1.0), "push_impulse_range"),
        ("push_impulse_range", 5.0, "push_impulse_range"),
        ("push", "yes", "push"),
        ("terrain", "lava", "terrain"),
        ("rough_amplitude", 0.5, "rough_amplitude"),
        ("control_dt", 0.015, "control_dt"),
        ("vx_range", (0.0, 9.0), "vx_range"),
        ("prior", "magic", "prior"),
        ("action", "torque", "action"),
        ("reward", {"alive": 1.0}, "reward"),
        ("controller.nope", 1, "controller.nope"),
        ("controller.step_adjust.nope", True, "controller.step_adjust.nope"),
        ("controller.control_dt.x", 1, "controller.control_dt.x"),
    ],
)
def test_bad_override_raises_value_error_naming_it(robot, key, value, named):
    with pytest.raises(ValueError, match=re.escape(named)):
        make(robot, **{key: value})


def test_controller_fields_are_set_by_their_dotted_path(robot):
    cfg = make_config(
        **{"controller.step_adjust.enabled": True, "controller.step_adjust.deadband": 0.02},
        alive=2.0,
    )
    default = WalkEnvConfig()
    assert cfg.controller.step_adjust.enabled and cfg.controller.step_adjust.deadband == 0.02
    assert not default.controller.step_adjust.enabled  # the default is untouched
    assert cfg.controller.gait == default.controller.gait and cfg.reward.alive == 2.0
    env = make(robot, **{"controller.step_adjust.enabled": True})
    assert env.unwrapped.controller.config.step_adjust.enabled  # the env's controller has it


def test_plan_action_needs_plan_prior(robot):
    with pytest.raises(ValueError, match="prior"):
        make(robot, prior="none", action="plan")


def test_config_max_episode_steps_is_checked():
    # (gym.make's own max_episode_steps argument is Gymnasium's TimeLimit, not this field)
    for bad in (0, 2.5, True):
        with pytest.raises(ValueError, match="max_episode_steps"):
            make_config(max_episode_steps=bad)


# --- 2. API checkers -----------------------------------------------------------------------------

CHECKED = [(WALK, {}), (PUSH, {}), (WALK, {"action": "plan"}), (WALK, {"prior": "none"})]


@pytest.mark.parametrize(("env_id", "kwargs"), CHECKED, ids=["walk", "push", "plan", "none"])
def test_env_checkers_pass_without_warnings(robot, env_id, kwargs):
    # The render check is left to test_rgb_array_rendering: check_env would also make a
    # render_mode="human" env, which needs a display.
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = make(robot, env_id, **kwargs)
        check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env)
        env.close()
    assert [str(w.message) for w in caught] == []


def test_observation_space_is_finite_and_holds_the_observations(robot):
    env = make(robot, PUSH)
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert space.dtype == np.float32 and env.action_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    obs, _ = env.reset(seed=3)
    env.action_space.seed(3)
    assert space.contains(obs)
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
        assert space.contains(obs)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the display check is Linux-only")
def test_human_render_without_display_raises(robot, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    env = make(robot, render_mode="human")
    env.reset(seed=0)
    with pytest.raises(RuntimeError, match="display"):
        env.render()


# --- 12. rendering -------------------------------------------------------------------------------


def test_rgb_array_rendering(robot):
    env = make(robot, render_mode="rgb_array")
    assert env.metadata["render_fps"] == 50 == env.unwrapped.metadata["render_fps"]
    assert G1WalkEnv.metadata["render_fps"] == 50
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # a picture, not a blank
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env_render_passive_checker(env.unwrapped)
    assert [str(w.message) for w in caught] == []
    env.close()
    env.close()  # closing twice is fine
    assert make(robot, control_dt=0.04).metadata["render_fps"] == 25
    plain = make(robot)
    plain.reset(seed=0)
    assert plain.render() is None  # render_mode None


def test_record_video(robot, tmp_path):
    env = make(robot, render_mode="rgb_array", max_episode_steps=8)
    folder = tmp_path / "videos"
    env = gym.wrappers.RecordVideo(env, str(folder), episode_trigger=lambda _: True)
    env.reset(seed=0)
    truncated = False
    while not truncated:
        _, _, terminated, truncated, _ = env.step(zeros(env))
        assert not terminated
    env.close()
    videos = list(folder.glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000
