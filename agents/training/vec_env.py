"""Vectorized environments for training on a few cores.

:class:`PinnedSubprocVecEnv` is stable-baselines3's ``SubprocVecEnv`` (same worker protocol,
same commands) with two changes that matter when the workers and the main process share a small
machine (2 vCPUs here, see ``docs/benchmarks.md``):

- each worker process is pinned to one CPU (``os.sched_setaffinity``, round robin over the CPUs
  this process may use), so the scheduler does not migrate an env between cores (cold caches)
  every time it wakes up;
- a worker waits for its next command by polling its pipe for up to ``spin_s`` seconds,
  yielding the CPU between polls, before it blocks. In a rollout the next action comes
  ≈ 0.1–0.5 ms after the last result; a worker that went to sleep for that long wakes up on a
  cold, idled vCPU and its next env step costs ≈ 10–20 % more. During a PPO update (seconds)
  the workers block after ``spin_s`` as usual.

Use :func:`make_vec_env` (``train.py`` and ``benchmarks/bench_env.py`` do), and
:func:`check_same_stack` on a training env and its evaluation env before training.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecEnvWrapper
from stable_baselines3.common.vec_env.base_vec_env import CloudpickleWrapper
from stable_baselines3.common.vec_env.subproc_vec_env import _worker

DEFAULT_SPIN_S = 0.002
#: what :func:`make_vec_env` can build
VEC_ENV_KINDS = ("batched", "subproc", "dummy")


class _PollingConnection:
    """A pipe end whose ``recv`` polls (yielding the CPU) for ``spin_s`` before it blocks."""

    def __init__(self, conn: mp.connection.Connection, spin_s: float) -> None:
        self._conn = conn
        self._spin_s = spin_s

    def recv(self) -> Any:
        conn = self._conn
        if self._spin_s > 0.0 and not conn.poll():
            end = time.perf_counter() + self._spin_s
            while time.perf_counter() < end:
                os.sched_yield()
                if conn.poll():
                    break
        return conn.recv()

    def __getattr__(self, name: str) -> Any:  # send, close, poll, ...
        return getattr(self._conn, name)


def _pinned_worker(
    remote: mp.connection.Connection,
    parent_remote: mp.connection.Connection,
    env_fn_wrapper: CloudpickleWrapper,
    cpu: int | None,
    spin_s: float,
) -> None:
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    _worker(_PollingConnection(remote, spin_s), parent_remote, env_fn_wrapper)


def worker_cpus(n_envs: int) -> list[int | None]:
    """The CPU each of ``n_envs`` workers is pinned to (round robin over the usable CPUs);
    ``None`` everywhere where the platform cannot pin (no ``os.sched_setaffinity``)."""
    if not hasattr(os, "sched_setaffinity"):
        return [None] * n_envs
    cpus = sorted(os.sched_getaffinity(0))
    return [cpus[i % len(cpus)] for i in range(n_envs)]


class PinnedSubprocVecEnv(SubprocVecEnv):
    """``SubprocVecEnv`` with pinned, polling workers (see the module docstring).

    Args:
        env_fns: one env constructor per worker.
        start_method: multiprocessing start method (default ``"fork"``: fast start, and the
            envs hold no threads before they are made).
        pin: pin worker ``i`` to CPU ``i mod n_cpus``.
        spin_s: how long (s) a worker polls for its next command before it blocks; 0 blocks
            at once (SB3's behaviour).
    """

    def __init__(
        self,
        env_fns: Sequence[Callable[[], gym.Env]],
        start_method: str = "fork",
        pin: bool = True,
        spin_s: float = DEFAULT_SPIN_S,
    ) -> None:
        if not (0.0 <= spin_s <= 0.1):
            raise ValueError(f"spin_s must be in [0, 0.1] s, got {spin_s}")
        self.waiting = False
        self.closed = False
        ctx = mp.get_context(start_method)
        n = len(env_fns)
        cpus = worker_cpus(n) if pin else [None] * n
        self.cpus = cpus
        pipes = [ctx.Pipe() for _ in range(n)]
        self.remotes = tuple(p[0] for p in pipes)
        self.work_remotes = tuple(p[1] for p in pipes)
        self.processes = []
        for work_remote, remote, env_fn, cpu in zip(
            self.work_remotes, self.remotes, env_fns, cpus, strict=True
        ):
            args = (work_remote, remote, CloudpickleWrapper(env_fn), cpu, spin_s)
            process = ctx.Process(target=_pinned_worker, args=args, daemon=True)
            process.start()
            self.processes.append(process)
            work_remote.close()
        self.remotes[0].send(("get_spaces", None))
        observation_space, action_space = self.remotes[0].recv()
        VecEnv.__init__(self, n, observation_space, action_space)


def make_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    subproc: bool = True,
    pin: bool = True,
    spin_s: float = DEFAULT_SPIN_S,
    kind: str | None = None,
    num_workers: int | None = None,
) -> VecEnv:
    """``n_envs`` envs seeded ``seed … seed + n_envs − 1``, with episode statistics.

    ``kind`` (one of :data:`VEC_ENV_KINDS`): ``"batched"``, the env's own vector env (one
    batch of robots per worker process, ``num_workers`` of them, default the usable CPUs;
    :func:`agents.training.vector_adapter.make_batched_vec_env`); ``"subproc"``, a
    :class:`PinnedSubprocVecEnv` of Monitor-wrapped envs (a ``DummyVecEnv`` for one env);
    ``"dummy"``, SB3's ``DummyVecEnv``. ``None``: ``"subproc"`` if ``subproc`` else ``"dummy"``.
    Every kind gives the same episodes for the same seed.
    """
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    kind = ("subproc" if subproc else "dummy") if kind is None else kind
    if kind not in VEC_ENV_KINDS:
        raise ValueError(f"kind must be one of {VEC_ENV_KINDS}, got {kind!r}")
    if kind == "batched":
        from agents.training.vector_adapter import make_batched_vec_env

        return make_batched_vec_env(env_id, n_envs, seed, env_kwargs, num_workers=num_workers)
    if kind == "subproc" and n_envs > 1:
        cls: type[VecEnv] = PinnedSubprocVecEnv
        kwargs: dict[str, Any] | None = {"pin": pin, "spin_s": spin_s}
    else:
        cls, kwargs = DummyVecEnv, None
    return sb3_make_vec_env(
        env_id,
        n_envs=n_envs,
        seed=seed,
        env_kwargs=env_kwargs,
        vec_env_cls=cls,
        vec_env_kwargs=kwargs,
    )


def wrapper_stack(venv: VecEnv) -> list[str]:
    """The names of the ``VecEnvWrapper`` classes around ``venv``'s base env, outermost first."""
    names = []
    while isinstance(venv, VecEnvWrapper):
        names.append(type(venv).__name__)
        venv = venv.venv
    return names


def check_same_stack(train_env: VecEnv, eval_env: VecEnv) -> None:
    """Raise ``ValueError`` unless ``eval_env`` is wrapped as ``train_env`` is, level by level.

    SB3's ``EvalCallback`` copies the VecNormalize statistics by walking both stacks in step
    (``sync_envs_normalization``): a stack of another depth fails there, at the first
    evaluation, after the training steps before it. This check fails before any step.
    """
    envs = (train_env, eval_env)
    train, evaluation = (" > ".join(wrapper_stack(e)) or "no wrapper" for e in envs)
    if train != evaluation:
        raise ValueError(
            f"the evaluation env must be wrapped as the training env: training {train}, "
            f"evaluation {evaluation}"
        )
