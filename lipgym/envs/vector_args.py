"""The arguments of the batched vector envs, checked and spread over their N robots: the seed
and config of each robot, its episode limit, the actions of a step, and the CPUs to use.

Shared by :class:`~lipgym.envs.vector_env.G1WalkVectorEnv` (N robots in one process) and
:class:`~lipgym.envs.vector_workers.G1WalkWorkersVectorEnv` (N robots over worker processes), so
that both reject bad input alike, naming the parameter (and the robot) before anything runs.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lipgym.envs.config import WalkEnvConfig, make_config
from lipgym.errors import ConfigError

__all__ = [
    "check_actions",
    "episode_limits",
    "physics_threads",
    "robot_configs",
    "robot_seeds",
    "usable_cpus",
]


def robot_seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    """The seed of each of ``n`` robots: ``seed + i`` for an int, a list of ``n`` as given, or
    ``None`` each."""
    if seed is None:
        return [None] * n
    if isinstance(seed, int | np.integer):
        return [int(seed) + i for i in range(n)]
    seeds = list(seed)
    if len(seeds) != n:
        raise ValueError(f"seed must be an int or {n} seeds, got {len(seeds)}")
    return seeds


def check_actions(actions: NDArray, n: int, size: int) -> NDArray[np.float64]:
    """``actions`` as an (n, size) float64 array; a ValueError naming the first robot whose
    action is NaN or infinite (nothing is applied), or the shape."""
    a = np.asarray(actions, dtype=np.float64)
    shape = (n, size)
    if a.shape != shape and a.size == n * size:
        a = a.reshape(shape)
    if a.shape != shape:
        raise ValueError(f"actions must have shape {shape}, got {np.shape(actions)}")
    finite = np.isfinite(a).all(axis=1)
    if not finite.all():
        bad = np.flatnonzero(~finite).tolist()
        raise ValueError(
            f"actions must be finite: robot {bad[0]} (of robots {bad}) has NaN or inf; "
            "nothing was applied"
        )
    return a


def usable_cpus() -> int:
    """The CPUs this process may run on (its affinity where the platform tells it)."""
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return cpus or 1


def robot_configs(
    config: WalkEnvConfig | Sequence[WalkEnvConfig] | None, n: int, **overrides: Any
) -> list[WalkEnvConfig]:
    """The config of each of ``n`` robots: ``config`` (one for all, or a list of ``n``) with
    ``overrides`` on each. A ConfigError names a robot whose config differs from robot 0's in
    anything but ``perturbation`` and ``max_episode_steps`` (the batched controller, action,
    observation and reward are one for all)."""
    if config is None or isinstance(config, WalkEnvConfig):
        return [make_config(config, **overrides)] * n
    configs = [make_config(c, **overrides) for c in config]
    if len(configs) != n:
        raise ValueError(f"config must be one WalkEnvConfig or {n} of them, got {len(configs)}")
    first = configs[0]
    for i, c in enumerate(configs[1:], 1):
        same = dataclasses.replace(
            c, perturbation=first.perturbation, max_episode_steps=first.max_episode_steps
        )
        if same != first:
            fields = [
                f.name
                for f in dataclasses.fields(WalkEnvConfig)
                if getattr(same, f.name) != getattr(first, f.name)
            ]
            raise ConfigError(
                f"config of robot {i} differs from robot 0's in {fields}: the robots of a "
                "vector env may differ only in perturbation and max_episode_steps"
            )
    return configs


def episode_limits(max_episode_steps: int | Sequence[int | None] | None, n: int) -> NDArray:
    """(n,) int64 step limits (``TimeLimit``'s) from one limit, one per robot, or ``None``
    (no limit: the largest int64)."""
    none = np.iinfo(np.int64).max
    values = (
        [max_episode_steps] * n
        if max_episode_steps is None or isinstance(max_episode_steps, int | np.integer)
        else list(max_episode_steps)
    )
    if len(values) != n:
        raise ValueError(f"max_episode_steps must be one limit or {n}, got {len(values)}")
    for v in values:
        if v is not None and (isinstance(v, bool) or not isinstance(v, int | np.integer) or v < 1):
            raise ValueError(f"max_episode_steps must be ints >= 1 (or None), got {v!r}")
    return np.array([none if v is None else int(v) for v in values], dtype=np.int64)


def physics_threads(num_threads: int | None, num_envs: int) -> int:
    """The physics threads of a vector env of ``num_envs`` robots: ``num_threads`` (default the
    usable CPUs), at most one per robot."""
    if num_threads is None:
        num_threads = usable_cpus()
    if not (isinstance(num_threads, int) and num_threads >= 1):
        raise ValueError(f"num_threads must be an int >= 1, got {num_threads!r}")
    return min(num_threads, num_envs)
