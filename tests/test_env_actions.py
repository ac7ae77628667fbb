"""The residual action of the Gymnasium environments: a zero action is the plan-only controller
(every action space), residual, NaN and out-of-range actions, plan-space and hybrid actions, and
zero-action survival. Determinism, observation, reward and termination: ``tests/test_env.py``."""

from __future__ import annotations

import math
import os

import mujoco
import numpy as np
import pytest
from envtools import (
    PUSH,
    assert_same_state,
    make,
    sim_state,
    zeros,
)
from gymnasium.utils.seeding import np_random

from lipgym.control import AnalyticalController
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
