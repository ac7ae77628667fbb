"""The Gymnasium environments' behaviour: zero action = the plan-only controller, determinism,
observation layout, reward terms, termination, action checks, plan actions and zero-action
survival. API and rendering: ``tests/test_env_api.py``; pushes, randomization and rough terrain:
``tests/test_env_perturbations.py``."""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest
from envtools import (
    PENALTIES,
    PUSH,
    TRACKING,
    assert_same_state,
    make,
    sim_state,
    zeros,
)
from gymnasium.utils.seeding import np_random

from lipgym.control import AnalyticalController
from lipgym.envs import WalkEnvConfig
from lipgym.envs.reward import TERMS
from lipgym.gait import Command
from lipgym.robots import reset_to_crouch

# --- 3. zero action = the analytical controller --------------------------------------------------


def _plan_only(robot, data, command, config, steps, n_ticks):
    """The plain plan-only loop on ``data`` from its current state (a fresh controller)."""
    ctl = AnalyticalController(robot, config)
    ctl.reset(data, Command(*command))
    for _ in range(steps * n_ticks):
        out = ctl.step(data)
        data.ctrl[:] = out.ctrl
        for _ in range(ctl.substeps):
            mujoco.mj_step(robot.model, data)
    return ctl


@pytest.mark.parametrize("action", ["joint", "plan", "hybrid"])
def test_zero_action_reproduces_the_analytical_controller_exactly(robot, action):
    seed, command = 11, (0.25, 0.02, 0.05)
    steps = 200 if action == "joint" else 100
    env = make(robot, action=action)
    u = env.unwrapped
    cfg, model = u.config, robot.model
    _, info = env.reset(seed=seed, options={"command": command})
    np.testing.assert_array_equal(info["command"], command)

    # (a) a second run from a copy of the env's state right after reset
    copied = mujoco.MjData(model)
    copied.qpos[:] = u.data.qpos
    copied.qvel[:] = u.data.qvel
    copied.act[:] = u.data.act
    copied.ctrl[:] = u.data.ctrl
    copied.time = u.data.time
    copied.qacc_warmstart[:] = u.data.qacc_warmstart  # the solver's warm start is state too
    # (b) the documented reset procedure, redone with the env's RNG
    redone = mujoco.MjData(model)
    rng, _ = np_random(seed)
    reset_to_crouch(model, redone, robot, rng=rng, noise=cfg.init_noise)
    redone.ctrl[:] = robot.crouch_ctrl
    for _ in range(round(cfg.settle_time / model.opt.timestep)):
        mujoco.mj_step(model, redone)
    np.testing.assert_array_equal(redone.qpos, u.data.qpos)

    x0 = float(u.data.qpos[0])
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(zeros(env))
        assert not (terminated or truncated)
    for data in (copied, redone):
        _plan_only(robot, data, command, cfg.controller, steps, u.n_ticks)
        np.testing.assert_array_equal(data.qpos, u.data.qpos)
        np.testing.assert_array_equal(data.qvel, u.data.qvel)
        assert data.time == u.data.time
    assert u.data.qpos[0] - x0 > 0.08  # it did walk (the start ramps the step up by 0.1 m/step)


def test_a_residual_changes_the_trajectory(robot):
    """The zero-action test can fail: any nonzero residual leaves the plan-only trajectory."""
    env_a, env_b = make(robot), make(robot)
    env_a.reset(seed=4)
    env_b.reset(seed=4)
    a = zeros(env_a)
    a[3] = 0.01  # 1 mrad on the left knee
    for _ in range(5):
        env_a.step(zeros(env_a))
        env_b.step(a)
    assert not np.array_equal(env_a.unwrapped.data.qpos, env_b.unwrapped.data.qpos)


def test_prior_none_holds_the_nominal_pose_at_zero_action(robot):
    env = make(robot, prior="none")
    u = env.unwrapped
    env.reset(seed=0)
    env.step(zeros(env))
    leg = robot.leg_actuator_ids
    np.testing.assert_array_equal(u.data.ctrl[leg], robot.crouch_qpos[robot.leg_qpos_adr])
    a = np.linspace(-1, 1, 12).astype(np.float32)
    env.step(a)
    np.testing.assert_allclose(
        u.data.ctrl[leg], robot.crouch_qpos[robot.leg_qpos_adr] + u.config.none_action_scale * a
    )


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
    assert np.mean(com["random"][10:]) < 0.8 * np.mean(com["zero"][10:])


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


# --- 9. action checks ----------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_action_raises_and_changes_nothing(robot, bad):
    env, twin = make(robot, PUSH), make(robot, PUSH)
    env.reset(seed=9)
    twin.reset(seed=9)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.5, 0.5, (4, 12)).astype(np.float32)
    for a in actions[:3]:
        env.step(a)
        twin.step(a)
    u = env.unwrapped
    before = sim_state(u.data)
    steps, last = u._steps, u._last_action.copy()
    a = actions[3].copy()
    a[5] = bad
    with pytest.raises(ValueError, match="finite"):
        env.step(a)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(11, dtype=np.float32))
    assert_same_state(sim_state(u.data), before)
    assert u._steps == steps
    np.testing.assert_array_equal(u._last_action, last)
    # nothing hidden moved either (controller, pushes, RNG): the next step is the twin's
    obs, r, *_ = env.step(actions[3])
    obs_t, r_t, *_ = twin.step(actions[3])
    np.testing.assert_array_equal(obs, obs_t)
    assert r == r_t


def test_out_of_range_actions_are_clipped(robot):
    env, twin = make(robot), make(robot)
    env.reset(seed=3)
    twin.reset(seed=3)
    rng = np.random.default_rng(2)
    for _ in range(5):
        big = rng.uniform(-4, 4, 12).astype(np.float32)
        obs, r, *_, info = env.step(big)
        obs_t, r_t, *_, info_t = twin.step(np.clip(big, -1, 1))
        np.testing.assert_array_equal(obs, obs_t)
        assert r == r_t
        assert info["reward_terms"] == info_t["reward_terms"]
    np.testing.assert_array_equal(env.unwrapped.data.qpos, twin.unwrapped.data.qpos)


# --- 13. plan-space actions ----------------------------------------------------------------------


def _record_replans(planner):
    """Wrap ``planner.replan``: record the reference state just before and after each call."""
    calls = []
    original = planner.replan

    def replan(t, *args, **kwargs):
        old = planner.plan
        plan = original(t, *args, **kwargs)
        calls.append((t, old, plan))
        return plan

    planner.replan = replan
    return calls


def _next_placement(u, global_index):
    plan = u.controller.planner.plan
    return np.array(plan.placements[global_index - plan.first_index].pose)


def test_plan_action_moves_the_next_footstep_with_a_c1_reference(robot):
    env, ref_env = make(robot, action="plan"), make(robot, action="plan")
    u, ref_u = env.unwrapped, ref_env.unwrapped
    for e in (env, ref_env):
        e.reset(seed=1, options={"command": (0.2, 0.0, 0.0)})
        for _ in range(10):  # in the start phase: the next footstep is placement 2
            e.step(zeros(e))
    calls = _record_replans(u.controller.planner)
    t = u.controller.time(u.data)
    yaw = u.controller.planner.reference(t).pelvis_yaw
    nominal = _next_placement(ref_u, 2)
    np.testing.assert_array_equal(_next_placement(u, 2), nominal)

    scale = u.config.plan_step_scale
    a = np.array([0.0, 0.0, 1.0, -0.5], dtype=np.float32)  # forward 5 cm, right 2.5 cm
    env.step(a)
    ref_env.step(zeros(ref_env))
    assert calls and calls[0][0] == t  # replanned at the step's start
    c, s = math.cos(yaw), math.sin(yaw)
    shift = scale * np.array([c + 0.5 * s, s - 0.5 * c])
    np.testing.assert_allclose(_next_placement(u, 2)[:2] - nominal[:2], shift, atol=1e-12)
    assert _next_placement(u, 2)[2] == nominal[2]  # yaw unchanged
    # the standing feet did not move
    for g in (0, 1):
        np.testing.assert_array_equal(_next_placement(u, g), _next_placement(ref_u, g))
    # the same action again moves nothing more; a zero action moves it back
    env.step(a)
    ref_env.step(zeros(ref_env))
    np.testing.assert_allclose(_next_placement(u, 2)[:2] - nominal[:2], shift, atol=1e-12)
    env.step(zeros(env))
    ref_env.step(zeros(ref_env))
    np.testing.assert_allclose(_next_placement(u, 2)[:2], nominal[:2], atol=1e-12)
    # every replan (the action's and the rolling horizon's) kept the CoM reference C¹ ...
    assert len(calls) >= 2
    for tc, old, new in calls:
        before, after = old.reference(tc), new.reference(tc)
        np.testing.assert_allclose(after.com_pos, before.com_pos, rtol=0, atol=1e-9)
        np.testing.assert_allclose(after.com_vel, before.com_vel, rtol=0, atol=1e-9)
    # ... and the move did change the CoM plan ahead: it heads for the moved footstep
    _, old, new = calls[0]
    ahead = t + 1.2  # the first step has landed
    dx = new.reference(ahead).com_pos - old.reference(ahead).com_pos
    assert np.dot(dx, shift) > 0.2 * scale**2


# --- 4. survival ---------------------------------------------------------------------------------

# 20 seeds × 1000 steps took 37 s alone and 63 s beside another job on the 2-core dev machine:
# the test runs 5 (all must survive: ≥ 19/20); the 20-seed acceptance run is
# ``python benchmarks/bench_env.py`` (measured 20/20), or LIPGYM_SURVIVAL_SEEDS=20 here.
SURVIVAL_SEEDS = int(os.environ.get("LIPGYM_SURVIVAL_SEEDS", "5"))


def test_zero_action_survives_1000_steps(robot):
    env = make(robot)
    survived = 0
    for seed in range(SURVIVAL_SEEDS):
        env.reset(seed=seed)
        a = zeros(env)
        for _ in range(1000):
            _, _, terminated, truncated, _ = env.step(a)
            if terminated or truncated:
                break
        survived += int(truncated and not terminated)
    assert survived * 20 >= 19 * SURVIVAL_SEEDS, f"{survived}/{SURVIVAL_SEEDS}"


def test_hybrid_action_is_the_joint_residual_then_the_plan_residual(robot):
    """The hybrid action's first 12 components act exactly as ``action="joint"``, its last 4
    exactly as ``action="plan"`` (same simulator state, bit for bit)."""
    rng = np.random.default_rng(3)
    joint_a = rng.uniform(-1, 1, (30, 12)).astype(np.float32)
    plan_a = rng.uniform(-1, 1, (30, 4)).astype(np.float32)
    for part, other, actions in (("joint", 12, joint_a), ("plan", 4, plan_a)):
        env, hybrid = make(robot, action=part), make(robot, action="hybrid")
        for e in (env, hybrid):
            e.reset(seed=5, options={"command": (0.2, 0.03, 0.0)})
        for a in actions:
            pad = np.zeros(16, dtype=np.float32)
            if part == "joint":
                pad[:12] = a
            else:
                pad[12:] = a
            env.step(a)
            hybrid.step(pad)
        assert other == env.unwrapped.action_size
        np.testing.assert_array_equal(env.unwrapped.data.qpos, hybrid.unwrapped.data.qpos)
        np.testing.assert_array_equal(env.unwrapped.data.qvel, hybrid.unwrapped.data.qvel)
    with pytest.raises(ValueError, match="needs prior='plan'"):
        make(robot, action="hybrid", prior="none")
