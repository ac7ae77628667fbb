"""The Gymnasium environments' behaviour: determinism, observation layout, reward terms,
termination and truncation. Actions and zero-action survival: ``tests/test_env_actions.py``; API
and rendering: ``tests/test_env_api.py``; pushes, randomization and rough terrain:
``tests/test_env_perturbations.py``."""

from __future__ import annotations

import numpy as np
import pytest
from envtools import (
    PENALTIES,
    PUSH,
    TRACKING,
    make,
    zeros,
)

from lipgym.envs import WalkEnvConfig
from lipgym.envs.reward import TERMS

# --- 5. determinism ------------------------------------------------------------------------------


def _rollout(robot, seed, actions, **kwargs):
    env = make(robot, PUSH, **kwargs)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rewards, pushes = [], []
    for a in actions:
        obs, r, terminated, truncated, _ = env.step(a)
        out.append(obs)
        rewards.append(r)
        if terminated or truncated:
            break
    for p in env.unwrapped.pushes.history:
        pushes.append((p.t_start, *p.force.tolist(), p.delivered))
    return np.array(out), np.array(rewards), pushes, env


def test_same_seed_same_rollout_bit_for_bit(robot):
    actions = np.random.default_rng(0).uniform(-0.15, 0.15, (100, 12)).astype(np.float32)
    # pushes, randomization, latency and observation noise all draw from the env's RNG
    kw = {"push_interval_range": (0.5, 1.0)}
    obs1, rew1, push1, env1 = _rollout(robot, 5, actions, **kw)
    obs2, rew2, push2, _ = _rollout(robot, 5, actions, **kw)
    assert len(rew1) == 100  # no fall: the whole sequence is compared
    assert push1, "a push should have happened"
    np.testing.assert_array_equal(obs1, obs2)
    np.testing.assert_array_equal(rew1, rew2)
    assert push1 == push2
    # reset(seed=s) again on the same env reproduces it too
    obs, _ = env1.reset(seed=5)
    np.testing.assert_array_equal(obs, obs1[0])


def test_different_seeds_differ(robot):
    infos, pushes = [], []
    for seed in (0, 1):
        env = make(robot, PUSH, push_interval_range=(0.2, 1.0))
        _, info = env.reset(seed=seed)
        infos.append(info)
        for _ in range(60):
            env.step(zeros(env))
            if env.unwrapped.pushes.history:
                break
        (p, *_) = env.unwrapped.pushes.history
        pushes.append(p)
    assert not np.allclose(infos[0]["command"], infos[1]["command"])
    assert pushes[0].t_start != pushes[1].t_start
    assert pushes[0].impulse != pushes[1].impulse
    assert not np.allclose(pushes[0].force, pushes[1].force)
    r0, r1 = infos[0]["randomization"], infos[1]["randomization"]
    assert r0.keys() == r1.keys() and all(r0[k] != r1[k] for k in r0)


def test_commands_are_drawn_from_the_configured_ranges(robot):
    env = make(robot, vx_range=(0.2, 0.3), vy_range=(0.0, 0.0), yaw_rate_range=(-0.1, 0.0))
    cmds = np.array([env.reset(seed=s)[1]["command"] for s in range(8)])
    assert np.all((cmds[:, 0] >= 0.2) & (cmds[:, 0] <= 0.3))
    assert np.all(cmds[:, 1] == 0.0)
    assert np.all((cmds[:, 2] >= -0.1) & (cmds[:, 2] <= 0.0))
    assert len(set(cmds[:, 0].tolist())) == 8


# --- 6. observation layout -----------------------------------------------------------------------


@pytest.mark.parametrize(("action", "size"), [("joint", 12), ("plan", 4), ("hybrid", 16)])
def test_layout_slices_cover_the_box_exactly(robot, action, size):
    env = make(robot, action=action)
    layout = env.unwrapped.layout
    slices = list(layout.slices.items())
    assert [name for name, _ in slices] == [name for name, _ in layout.blocks]
    stop = 0
    for (name, sl), (_, n) in zip(slices, layout.blocks, strict=True):
        assert sl.start == stop and sl.stop - sl.start == n, name
        stop = sl.stop
    assert stop == layout.size == env.observation_space.shape[0]
    assert layout.slices["last_action"].stop - layout.slices["last_action"].start == size
    assert env.action_space.shape == (size,)
    assert f"| last_action | 33:{33 + size} |" in layout.table()


def test_observation_blocks_have_the_right_content(robot):
    env = make(robot)
    u = env.unwrapped
    sl = u.layout.slices
    obs, info = env.reset(seed=5)
    np.testing.assert_allclose(obs[sl["gravity"]], [0, 0, -1], atol=0.05)  # upright
    np.testing.assert_allclose(np.linalg.norm(obs[sl["gravity"]]), 1.0, atol=1e-6)
    assert np.max(np.abs(obs[sl["joint_pos"]])) < 0.08  # at the (settled) crouch
    assert np.max(np.abs(obs[sl["base_lin_vel"]])) < 0.15  # standing
    np.testing.assert_array_equal(obs[sl["command"]], np.float32(info["command"]))
    np.testing.assert_array_equal(obs[sl["last_action"]], 0.0)
    np.testing.assert_array_equal(obs[sl["phase"]], [0.0, 1.0])
    np.testing.assert_array_equal(obs[sl["contact_plan"]], [1.0, 1.0])
    np.testing.assert_allclose(obs[sl["com_error"]], 0.0, atol=1e-6)  # the plan starts there
    # joint_pos is q − the nominal crouch, joint_vel the leg joint velocities
    q = u.data.qpos[robot.leg_qpos_adr] - robot.crouch_qpos[robot.leg_qpos_adr]
    np.testing.assert_allclose(obs[sl["joint_pos"]], q, atol=1e-6)
    np.testing.assert_allclose(obs[sl["joint_vel"]], u.data.qvel[robot.leg_dof_adr], atol=1e-5)
    # the next footsteps lie ahead of the pelvis, one left and one right
    steps = obs[sl["next_footsteps"]].reshape(2, 3)
    assert steps[0, 1] * steps[1, 1] < 0

    rng = np.random.default_rng(1)
    phases, saw_single = [], False
    for k in range(45):
        a = rng.uniform(-0.2, 0.2, 12).astype(np.float32)
        obs, _, _, _, info = env.step(a)
        np.testing.assert_array_equal(obs[sl["last_action"]], a)
        np.testing.assert_array_equal(obs[sl["command"]], np.float32(info["command"]))
        np.testing.assert_allclose(np.linalg.norm(obs[sl["phase"]]), 1.0, atol=1e-6)
        phases.append(info["phase"])
        if info["phase"] == "start":
            np.testing.assert_array_equal(obs[sl["contact_plan"]], [1.0, 1.0])
        elif info["phase"] == "single":
            saw_single = True
            assert obs[sl["contact_plan"]].sum() == 1.0
        assert k > 30 or info["phase"] == "start"  # start_duration 0.8 s = 40 steps
    assert saw_single


# --- 7. reward -----------------------------------------------------------------------------------


def _check_terms(terms, reward, w, a, prev):
    assert tuple(terms) == TERMS
    assert reward == sum(terms.values())
    for name in TRACKING:
        assert 0.0 <= terms[name] <= getattr(w, name), name
    assert terms["alive"] == w.alive
    for name in PENALTIES:
        assert terms[name] <= 0.0, name
    assert terms["action_magnitude"] == pytest.approx(-w.action_magnitude * np.mean(a**2))
    assert terms["action_rate"] == pytest.approx(-w.action_rate * np.mean((a - prev) ** 2))


def test_reward_terms_signs_scales_and_sum(robot):
    env = make(robot)
    w = env.unwrapped.config.reward
    com = {}
    for name, scale in (("zero", 0.0), ("random", 1.0)):
        rng = np.random.default_rng(0)
        env.reset(seed=5, options={"command": (0.2, 0.0, 0.0)})
        prev = np.zeros(12)
        com[name] = []
        for _ in range(50):
            a = (scale * rng.uniform(-1, 1, 12)).astype(np.float32)
            _, reward, terminated, _, info = env.step(a)
            _check_terms(info["reward_terms"], reward, w, a.astype(float), prev)
            com[name].append(info["reward_terms"]["com_tracking"])
            prev = a.astype(float)
            if terminated:
                break
        if name == "zero":
            t = info["reward_terms"]
            assert t["action_magnitude"] == 0.0 and t["action_rate"] == 0.0
            assert t["com_tracking"] > 0.5 * w.com_tracking  # the plan-only walk tracks its plan
    # random residuals cost CoM tracking (the recovery re-anchors the plan on the measured
    # state where they throw the DCM off, so the term falls on average by ≈ 10 % on the
    # registered controller, not to zero)
    assert np.mean(com["random"][10:]) < 0.95 * np.mean(com["zero"][10:])
    assert min(com["random"][10:]) < 0.6 * w.com_tracking  # and at times far below the plan


def test_action_magnitude_grows_with_the_action(robot):
    env = make(robot)
    env.reset(seed=2)
    mags = []
    for c in (0.0, 0.2, 0.5, 1.0, 3.0):  # 3.0 is clipped to 1.0
        _, _, _, _, info = env.step(np.full(12, c, dtype=np.float32))
        mags.append(info["reward_terms"]["action_magnitude"])
    assert mags[0] == 0.0
    assert mags[0] > mags[1] > mags[2] > mags[3]
    assert mags[3] == mags[4] == pytest.approx(-env.unwrapped.config.reward.action_magnitude)


def test_reward_weights_scale_the_terms(robot):
    env = make(robot, com_tracking=0.0, alive=3.0, action_magnitude=1.0)
    env.reset(seed=2)
    _, reward, _, _, info = env.step(np.full(12, 0.5, dtype=np.float32))
    t = info["reward_terms"]
    assert t["com_tracking"] == 0.0
    assert t["alive"] == 3.0
    assert t["action_magnitude"] == pytest.approx(-0.25)
    assert reward == sum(t.values())


# --- 8. termination and truncation ---------------------------------------------------------------

FALLS = {"pelvis_height", "tilt", "non_foot_contact"}


def test_a_huge_push_terminates(robot):
    env = make(
        robot,
        push=True,
        push_impulse_range=(100.0, 100.0),
        push_interval_range=(0.2, 0.2),
        push_angle_range=(0.0, 0.0),
    )
    env.reset(seed=0)
    for _ in range(150):
        _, reward, terminated, truncated, info = env.step(zeros(env))
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination"] in FALLS
    assert info["push_count"] >= 1
    assert reward == sum(info["reward_terms"].values())


def test_pelvis_height_and_tilt_terminations(robot):
    env = make(robot, min_pelvis_height=0.99)  # above the standing pelvis: the first step ends
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(zeros(env))
    assert terminated and not truncated and info["termination"] == "pelvis_height"

    env = make(  # a push the walk survives, but not the strict tilt limit
        robot, max_tilt=0.05, push=True, push_impulse_range=(30, 30), push_interval_range=(0.2, 0.2)
    )
    env.reset(seed=0)
    for _ in range(50):
        _, _, terminated, _, info = env.step(zeros(env))
        if terminated:
            break
    assert terminated and info["termination"] == "tilt"


@pytest.mark.parametrize("how", ["config", "time_limit"])
def test_truncation_at_max_episode_steps(robot, how):
    if how == "config":  # the env's own truncation (the config field)
        env = make(robot, config=WalkEnvConfig(max_episode_steps=20))
        assert env.unwrapped.config.max_episode_steps == 20
    else:  # gym.make's argument: Gymnasium's TimeLimit wrapper
        env = make(robot, max_episode_steps=20)
        assert env.spec.max_episode_steps == 20
    for seed in (0, 1):  # and again after a reset
        env.reset(seed=seed)
        for k in range(1, 21):
            _, _, terminated, truncated, info = env.step(zeros(env))
            assert not terminated and info["termination"] is None
            assert truncated == (k == 20)


def test_step_before_reset_raises(robot):
    env = make(robot).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(12, dtype=np.float32))
