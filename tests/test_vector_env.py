"""The batched vector env: the same transitions as N single envs, autoreset modes, bad actions,
and the SB3 adapter (the same episodes as SB3's DummyVecEnv of Monitor-wrapped envs)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import lipgym  # (registers the ids)
import lipgym.errors
from agents.training.vector_adapter import VectorEnvAdapter, make_batched_vec_env, unbatch_info
from lipgym.envs import G1WalkVectorEnv, G1WalkWorkersVectorEnv

ID = "lipgym/G1Walk-v0"


def _vec(robot, n, env_id=ID, **kw):
    kw.setdefault("num_workers", 1)  # in this process: its envs can be inspected
    return gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", robot=robot, **kw
    )


def _singles(robot, n, env_id=ID, **kw):
    return [gym.make(env_id, robot=robot, **kw) for _ in range(n)]


def _actions(rng, n, size, scale=0.3):
    return (scale * rng.standard_normal((n, size))).astype(np.float32)


def test_make_vec_gives_the_batched_env(robot):
    workers = gym.make_vec(ID, num_envs=3, vectorization_mode="vector_entry_point", num_workers=2)
    assert isinstance(workers, G1WalkWorkersVectorEnv) and workers.num_workers == 2
    workers.close()
    venv = _vec(robot, 3)
    assert isinstance(venv, G1WalkVectorEnv)
    assert venv.num_envs == 3
    assert venv.observation_space.shape == (3, *venv.single_observation_space.shape)
    assert venv.action_space.shape == (3, 12)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    venv.close()


@pytest.mark.parametrize(
    ("env_id", "kw"),
    [
        ("lipgym/G1WalkPush-v0", {"push_interval_range": (0.1, 0.3)}),  # pushes, DR, latency
        (ID, {"action": "hybrid", "obs_noise": 1.0}),
        (ID, {"action": "plan"}),
        (ID, {"prior": "none"}),
        (ID, {"terrain": "rough"}),
    ],
)
def test_robots_make_the_transitions_of_single_envs(robot, env_id, kw):
    """Robot i of reset(seed=s) steps exactly as a single env reset with seed s + i (threads on),
    through an episode end and the next-step autoreset."""
    n, seed = 3, 7
    venv = _vec(robot, n, env_id, num_threads=2, max_episode_steps=15, **kw)
    singles = _singles(robot, n, env_id, max_episode_steps=15, **kw)
    obs, _ = venv.reset(seed=seed)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=seed + i)[0])
    rng = np.random.default_rng(0)
    done = np.zeros(n, dtype=bool)
    pushed = False
    for _ in range(20):  # past the truncation at 15 steps
        a = _actions(rng, n, venv.action_size)
        obs, rew, term, trunc, _ = venv.step(a)
        for i, env in enumerate(singles):
            if done[i]:  # NextStep: this step reset robot i
                o, r, te, tr = env.reset()[0], 0.0, False, False
            else:
                o, r, te, tr, _ = env.step(a[i])
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
        done = term | trunc
        pushed |= any(len(e.unwrapped.pushes.history) for e in singles)
    assert pushed == env_id.endswith("Push-v0")
    np.testing.assert_array_equal(
        venv.envs[1].data.qpos, singles[1].unwrapped.data.qpos
    )  # the simulation itself, not only what is observed
    venv.close()


def test_nan_action_raises_naming_the_robot_before_any_physics(robot):
    venv = _vec(robot, 3)
    venv.reset(seed=0)
    venv.step(np.zeros((3, 12), np.float32))
    before = [env.data.qpos.copy() for env in venv.envs]
    times = [env.data.time for env in venv.envs]
    a = np.zeros((3, 12), np.float32)
    a[2, 5] = np.nan
    with pytest.raises(ValueError, match="robot 2"):
        venv.step(a)
    for env, q, t in zip(venv.envs, before, times, strict=True):
        np.testing.assert_array_equal(env.data.qpos, q)
        assert env.data.time == t
    with pytest.raises(ValueError, match=r"shape \(3, 12\)"):
        venv.step(np.zeros((2, 12)))
    venv.close()


def test_bad_arguments_raise(robot):
    with pytest.raises(ValueError, match="num_envs"):
        G1WalkVectorEnv(0, robot=robot)
    with pytest.raises(ValueError, match="num_threads"):
        G1WalkVectorEnv(2, robot=robot, num_threads=0)
    venv = G1WalkVectorEnv(2, robot=robot)
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="seeds"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(ValueError, match="command"):
        venv.reset(seed=0, options={"command": np.zeros((3, 3))})
    venv.close()


def test_same_step_autoreset_reports_the_final_observation(robot):
    n = 2
    venv = _vec(robot, n, autoreset_mode="SameStep", max_episode_steps=5)
    singles = _singles(robot, n, max_episode_steps=5)
    venv.reset(seed=3)
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    for step in range(1, 8):
        obs, _, _, trunc, info = venv.step(np.zeros((n, 12), np.float32))
        for i, env in enumerate(singles):
            o, _, _, tr, _ = env.step(np.zeros(12, np.float32))
            assert trunc[i] == tr == (step == 5)
            if tr:
                np.testing.assert_array_equal(info["final_obs"][i], o)
                assert info["final_info"]["_termination"][i]
                o = env.reset()[0]
            np.testing.assert_array_equal(obs[i], o)
    venv.close()


def test_disabled_autoreset_and_reset_mask(robot):
    venv = _vec(robot, 3, autoreset_mode="Disabled")
    obs0, _ = venv.reset(seed=1, options={"command": (0.2, 0.0, 0.0)})
    for _ in range(3):
        obs, *_ = venv.step(np.zeros((3, 12), np.float32))
    t = [env.data.time for env in venv.envs]
    mask = np.array([False, True, False])
    obs, _ = venv.reset(seed=1, options={"reset_mask": mask, "command": (0.2, 0.0, 0.0)})
    np.testing.assert_array_equal(obs[1], obs0[1])  # robot 1 again from seed 1 + 1
    assert venv.envs[0].data.time == t[0] and venv.envs[2].data.time == t[2]
    venv.close()


def test_disabled_autoreset_leaves_an_ended_robot_alone(robot):
    """Disabled: a robot whose episode ended is not stepped again until it is reset; its
    steps repeat its final observation and flags with a zero reward and no info."""
    venv = _vec(robot, 2, autoreset_mode="Disabled", max_episode_steps=[2, None])
    venv.reset(seed=0)
    zero = np.zeros((2, 12), np.float32)
    for _ in range(2):
        obs, rew, _, trunc, _ = venv.step(zero)
    assert trunc.tolist() == [True, False] and rew[0] != 0.0
    t = venv.envs[0].data.time
    obs2, rew2, _, trunc2, info = venv.step(zero)
    np.testing.assert_array_equal(obs2[0], obs[0])
    assert venv.envs[0].data.time == t and venv.envs[1].data.time > t
    assert rew2[0] == 0.0 and trunc2.tolist() == [True, False]
    assert info["_time"].tolist() == [False, True]
    venv.reset(options={"reset_mask": np.array([True, False])})
    t = venv.envs[0].data.time
    venv.step(zero)
    assert venv.envs[0].data.time > t  # stepped again after its reset
    venv.close()


@pytest.mark.parametrize("workers", [1, 2])
def test_robots_may_differ_in_perturbation_and_episode_length(robot, workers):
    """One config per robot (a push draw each, its own episode length): robot i steps as a
    single env of its own config."""
    pushes = [(0.3, 0.0), (0.2, 1.5), (0.4, -2.0)]
    kws = [
        {"push_interval_range": (t, t), "push_angle_range": (a, a), "push_impulse_range": (8, 8)}
        for t, a in pushes
    ]
    configs = [lipgym.envs.make_config(None, push=True, **kw) for kw in kws]
    limits = [30, 20, None]
    venv = G1WalkVectorEnv(
        3, config=configs, robot=robot, max_episode_steps=limits, autoreset_mode="Disabled"
    )
    if workers > 1:
        venv.close()
        venv = gym.make_vec(
            ID,
            num_envs=3,
            vectorization_mode="vector_entry_point",
            config=configs,
            max_episode_steps=limits,
            autoreset_mode="Disabled",
            num_workers=workers,
        )
    singles = [
        gym.make(ID, robot=robot, push=True, max_episode_steps=m, **kw)
        for kw, m in zip(kws, limits, strict=True)
    ]
    obs, _ = venv.reset(seed=4)
    for i, env in enumerate(singles):
        np.testing.assert_array_equal(obs[i], env.reset(seed=4 + i)[0])
    done = np.zeros(3, dtype=bool)
    for _ in range(32):
        obs, rew, term, trunc, info = venv.step(np.zeros((3, 12), np.float32))
        for i, env in enumerate(singles):
            if done[i]:
                continue
            o, r, te, tr, inf = env.step(np.zeros(12, np.float32))
            np.testing.assert_array_equal(obs[i], o)
            assert (rew[i], term[i], trunc[i]) == (r, te, tr)
            assert info["push_count"][i] == inf["push_count"]
        done |= term | trunc
    assert done[:2].all() and not done[2]
    starts = [e.unwrapped.pushes.history[0].t_start for e in singles]
    assert len(set(starts)) == 3  # each robot its own push
    venv.close()


def test_robot_configs_may_not_differ_elsewhere(robot):
    configs = [lipgym.envs.make_config(None), lipgym.envs.make_config(None, residual_scale=0.2)]
    with pytest.raises(lipgym.errors.ConfigError, match=r"robot 1 .*residual_scale"):
        G1WalkVectorEnv(2, config=configs, robot=robot)
    with pytest.raises(ValueError, match="2 of them"):
        G1WalkVectorEnv(2, config=configs[:1], robot=robot)
    with pytest.raises(ValueError, match="max_episode_steps"):
        G1WalkVectorEnv(2, robot=robot, max_episode_steps=[3, 0])


def test_merge_infos_of_groups():
    from lipgym.envs.vector_infos import merge_infos

    a = {"x": np.array([1.0, 2.0]), "_x": np.array([True, True]), "t": np.array(["a", None])}
    a["_t"] = np.array([True, False])
    a["d"], a["_d"] = {"y": np.array([5, 6]), "_y": np.array([True, True])}, np.array([True] * 2)
    b = {"x": np.array([3.0]), "_x": np.array([True]), "z": np.array([7]), "_z": np.array([True])}
    out = merge_infos([a, b], [0, 2], 3)
    np.testing.assert_array_equal(out["x"], [1.0, 2.0, 3.0])
    assert out["_x"].tolist() == [True, True, True]
    assert out["t"].tolist() == ["a", None, None] and out["_t"].tolist() == [True, False, False]
    assert out["z"].tolist() == [0, 0, 7] and out["_z"].tolist() == [False, False, True]
    assert out["d"]["y"].tolist() == [5, 6, 0] and out["d"]["_y"].tolist() == [True, True, False]
    assert out["_d"].tolist() == [True, True, False]


def test_unbatch_info_follows_the_masks():
    info = {"a": np.array([1, 2]), "_a": np.array([True, False]), "d": {"x": np.array([3, 4])}}
    info["_d"] = np.array([True, True])
    assert unbatch_info(info, 2) == [{"a": 1, "d": {"x": 3}}, {"d": {"x": 4}}]


def test_sb3_adapter_gives_the_episodes_of_dummy_vec_env(robot):
    """The adapter (``train.py``'s default) and SB3's DummyVecEnv of Monitor-wrapped envs, same
    seed: the same observations, rewards, dones, terminal observations and episode stats."""
    from agents.training.vec_env import make_vec_env

    n, kw = 2, {"robot": robot, "max_episode_steps": 6}
    ours = make_batched_vec_env(ID, n, seed=5, env_kwargs=kw)
    ref = make_vec_env(ID, n, seed=5, env_kwargs=kw, subproc=False)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    rng = np.random.default_rng(1)
    ended = 0
    for _ in range(14):
        a = _actions(rng, n, 12)
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for x, y, done in zip(i1, i2, d1, strict=True):
            assert x["termination"] == y["termination"]
            if done:
                ended += 1
                np.testing.assert_array_equal(x["terminal_observation"], y["terminal_observation"])
                assert x["TimeLimit.truncated"] == y["TimeLimit.truncated"]
                assert x["episode"]["r"] == pytest.approx(y["episode"]["r"])
                assert x["episode"]["l"] == y["episode"]["l"]
    assert ended == 2 * n
    ours.close()
    with pytest.raises(ValueError, match="SameStep"):
        VectorEnvAdapter(_vec(robot, 1))


@pytest.mark.parametrize(
    "mode", [AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP, AutoresetMode.DISABLED]
)
def test_first_tick_run_ahead_keeps_the_transitions(robot, mode):
    """run_first_tick_ahead() between steps (as a worker runs it while the policy acts) gives
    the same transitions bit for bit, through episode ends, full resets and a rejected NaN
    action; a reset of some robots after it raises and changes nothing; it does not run where
    the actions reach the tick."""
    n, kw = 4, {"max_episode_steps": 9, "push_interval_range": (0.1, 0.3), "autoreset_mode": mode}
    ours = _vec(robot, n, "lipgym/G1WalkPush-v0", **kw)
    ref = _vec(robot, n, "lipgym/G1WalkPush-v0", **kw)
    for venv in (ours, ref):
        venv.reset(seed=5)
    assert ours.run_first_tick_ahead() and not ours.run_first_tick_ahead()  # once per step
    rng = np.random.default_rng(4)
    ran = 0
    for k in range(30):
        if k == 6:
            with pytest.raises(ValueError, match="reset_mask"):
                ours.reset(seed=1, options={"reset_mask": np.array([True, False, False, False])})
        if k in (6, 17):  # every robot
            o1, _ = ours.reset(seed=50 + k)
            o2, _ = ref.reset(seed=50 + k)
            assert o1.tobytes() == o2.tobytes()
            ran += ours.run_first_tick_ahead()
        if k == 11:
            bad = _actions(rng, n, 12)
            bad[2, 5] = np.nan
            for venv in (ours, ref):
                with pytest.raises(ValueError, match="robot 2"):
                    venv.step(bad)
        a = _actions(rng, n, 12)
        r1, r2 = ours.step(a), ref.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            assert np.asarray(x).tobytes() == np.asarray(y).tobytes()
        assert r1[4].keys() == r2[4].keys()
        for key in ("termination", "push_count", "time"):
            if key in r1[4]:
                np.testing.assert_array_equal(r1[4][key], r2[4][key])
        ran += ours.run_first_tick_ahead()
    assert ran >= 20  # not while every robot has ended ("Disabled")
    planned = _vec(robot, 2, "lipgym/G1WalkPush-v0", action="plan")
    planned.reset(seed=0)
    assert not planned.run_first_tick_ahead()
    for venv in (ours, ref, planned):
        venv.close()


@pytest.mark.parametrize("ahead", [False, True])
def test_worker_processes_make_the_same_transitions(robot, ahead):
    """Robots spread over 2 worker processes step as the same robots in one process: the same
    observations, rewards, flags and infos, through episode ends and autoresets (with the
    workers running each first tick ahead, or not)."""
    n, kw = 5, {"max_episode_steps": 7, "push_interval_range": (0.1, 0.2)}
    ours = _vec(robot, n, "lipgym/G1WalkPush-v0", num_workers=2, first_tick_ahead=ahead, **kw)
    ref = _vec(robot, n, "lipgym/G1WalkPush-v0", **kw)
    assert isinstance(ours, G1WalkWorkersVectorEnv)
    cmd = np.array([[0.1 * i, 0.0, 0.0] for i in range(n)])
    o1, i1 = ours.reset(seed=11, options={"command": cmd})
    o2, i2 = ref.reset(seed=11, options={"command": cmd})
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(i1["command"], i2["command"])
    rng = np.random.default_rng(2)
    stepped = 0
    for _ in range(16):
        a = _actions(rng, n, 12)
        r1, r2 = ours.step(a), ref.step(a)
        for x, y in zip(r1[:4], r2[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        assert r1[4].keys() == r2[4].keys()
        if "reward_terms" not in r1[4]:  # every robot reset in this step
            continue
        stepped += 1
        for key in ("_reward_terms", "termination", "push_count", "time"):
            np.testing.assert_array_equal(r1[4][key], r2[4][key])
        np.testing.assert_array_equal(
            r1[4]["reward_terms"]["com_tracking"], r2[4]["reward_terms"]["com_tracking"]
        )
    assert stepped >= 12
    bad = np.zeros((n, 12))
    bad[3, 0] = np.inf
    with pytest.raises(ValueError, match="robot 3"):
        ours.step(bad)
    if ahead:
        with pytest.raises(ValueError, match="first_tick_ahead"):
            ours.reset(options={"reset_mask": np.arange(n) < 2})
    ours.close()
    ref.close()


def test_a_dead_worker_is_reported(robot):
    venv = _vec(robot, 2, num_workers=2)
    venv.reset(seed=0)
    venv._procs[1].kill()
    venv._procs[1].join()
    with pytest.raises(RuntimeError, match=r"worker 1 \(robots 1–1\) exited"):
        venv.step(np.zeros((2, 12)))
    venv.close()
