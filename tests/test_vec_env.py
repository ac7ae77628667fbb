"""agents.training.vec_env: pinned, polling subprocess workers give the same episodes as
in-process envs."""

from __future__ import annotations

import os

import numpy as np
import pytest

from agents.training.vec_env import PinnedSubprocVecEnv, make_vec_env, worker_cpus

ENV = "lipgym/G1Walk-v0"


def _rollout(venv, steps: int) -> tuple[np.ndarray, np.ndarray]:
    venv.seed(3)
    obs = [venv.reset()]
    rng = np.random.default_rng(0)
    rewards = []
    for _ in range(steps):
        a = rng.uniform(-1, 1, size=(venv.num_envs, *venv.action_space.shape)).astype(np.float32)
        o, r, _, _ = venv.step(a)
        obs.append(o)
        rewards.append(r)
    return np.stack(obs), np.stack(rewards)


def test_pinned_subproc_matches_in_process_bit_for_bit():
    dummy = make_vec_env(ENV, 2, 0, subproc=False)
    sub = make_vec_env(ENV, 2, 0, subproc=True)
    try:
        assert isinstance(sub, PinnedSubprocVecEnv)
        o1, r1 = _rollout(dummy, 30)
        o2, r2 = _rollout(sub, 30)
    finally:
        dummy.close()
        sub.close()
    assert o1.shape == (31, 2, dummy.observation_space.shape[0])
    np.testing.assert_array_equal(o1, o2)
    # DummyVecEnv keeps rewards in float32, SubprocVecEnv stacks the envs' Python floats
    np.testing.assert_array_equal(r1, r2.astype(np.float32))


@pytest.mark.skipif(not hasattr(os, "sched_setaffinity"), reason="no CPU affinity on this OS")
def test_workers_are_pinned_round_robin_and_blocking_mode_works():
    cpus = sorted(os.sched_getaffinity(0))
    assert worker_cpus(len(cpus) + 1) == [*cpus, cpus[0]]
    venv = make_vec_env(ENV, 2, 0, subproc=True, spin_s=0.0)
    try:
        for proc, cpu in zip(venv.processes, venv.cpus, strict=True):
            assert os.sched_getaffinity(proc.pid) == {cpu}
        venv.reset()
        obs, _, _, infos = venv.step(np.zeros((2, *venv.action_space.shape), dtype=np.float32))
        assert obs.shape[0] == 2 and "reward_terms" in infos[0]
    finally:
        venv.close()
    unpinned = make_vec_env(ENV, 2, 0, subproc=True, pin=False)
    try:
        assert unpinned.cpus == [None, None]
        assert os.sched_getaffinity(unpinned.processes[0].pid) == set(cpus)
    finally:
        unpinned.close()


def test_bad_arguments_are_named():
    with pytest.raises(ValueError, match="spin_s"):
        PinnedSubprocVecEnv([], spin_s=1.0)
    with pytest.raises(ValueError, match="n_envs"):
        make_vec_env(ENV, 0, 0)
