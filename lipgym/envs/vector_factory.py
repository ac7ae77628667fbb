"""The registered ids' vector entry point: the batched vector env in this process or over
worker processes, whichever the arguments ask for."""

from __future__ import annotations

from typing import Any

from gymnasium.vector import VectorEnv

from lipgym.envs.vector_args import usable_cpus
from lipgym.envs.vector_env import G1WalkVectorEnv
from lipgym.envs.vector_workers import G1WalkWorkersVectorEnv

__all__ = ["make_vector_env"]


def make_vector_env(num_envs: int, num_workers: int | None = None, **kwargs: Any) -> VectorEnv:
    """The registered ids' ``vector_entry_point``: N robots over ``num_workers`` processes
    (default: the usable CPUs; :class:`~lipgym.envs.vector_workers.G1WalkWorkersVectorEnv`),
    or in this process (:class:`~lipgym.envs.vector_env.G1WalkVectorEnv`) with one worker or
    one robot. ``kwargs``: the vector env's arguments (``first_tick_ahead`` only matters for
    worker processes)."""
    if num_workers is None:
        num_workers = usable_cpus()
    if not (isinstance(num_workers, int) and num_workers >= 1):
        raise ValueError(f"num_workers must be an int >= 1, got {num_workers!r}")
    if min(num_workers, num_envs) <= 1:
        kwargs.pop("first_tick_ahead", None)  # nothing to overlap in one process
        return G1WalkVectorEnv(num_envs, **kwargs)
    kwargs.pop("num_threads", None)  # each worker steps its physics in its own thread
    return G1WalkWorkersVectorEnv(num_envs, num_workers=num_workers, **kwargs)
