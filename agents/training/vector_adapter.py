"""A Gymnasium ``VectorEnv`` seen as a stable-baselines3 ``VecEnv``.

:class:`VectorEnvAdapter` wraps a vector env built with ``autoreset_mode="SameStep"`` (the
convention SB3 follows: the observation returned with ``done`` is the next episode's first, the
last one is ``info["terminal_observation"]``). Gymnasium's batched ``info`` (a dict of arrays with
``_key`` masks) becomes SB3's list of per-env dicts, with ``TimeLimit.truncated`` set where an
episode was truncated and not terminated. Seeds set by ``seed(s)`` reach the vector env's next
``reset`` as ``s, s + 1, …``, as SB3's ``DummyVecEnv`` and ``SubprocVecEnv`` seed their envs, so
the same seed gives the same episodes through either.

Wrap it in SB3's ``VecMonitor`` for the ``info["episode"]`` statistics (:func:`make_batched_vec_env`
does).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvStepReturn

__all__ = ["VectorEnvAdapter", "make_batched_vec_env", "unbatch_info"]


def unbatch_info(info: dict[str, Any], n: int) -> list[dict[str, Any]]:
    """Gymnasium's vector ``info`` (arrays with ``_key`` masks, nested dicts alike) as ``n``
    per-env dicts, each holding the keys its env reported."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in info.items():
        if key.startswith("_"):
            continue
        mask = info.get(f"_{key}")
        rows = unbatch_info(value, n) if isinstance(value, dict) else value
        for i in range(n):
            if mask is None or mask[i]:
                out[i][key] = rows[i]
    return out


class VectorEnvAdapter(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` with ``SameStep`` autoreset (module
    docstring).

    Args:
        venv: the vector env (e.g. ``gym.make_vec(id, num_envs=N,
            vectorization_mode="vector_entry_point", autoreset_mode="SameStep")``).
    """

    def __init__(self, venv: gym.vector.VectorEnv) -> None:
        mode = venv.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                f"the vector env must autoreset in the same step (autoreset_mode='SameStep'), "
                f"got {mode!r}"
            )
        self.venv = venv
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)
        self._actions: np.ndarray | None = None
        self.render_mode = getattr(venv, "render_mode", None)

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        options = self._options[0] if self._options and self._options[0] else None
        obs, info = self.venv.reset(seed=seeds, options=options)
        self.reset_infos = unbatch_info(info, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_async() must come before step_wait()")
        obs, rewards, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        n = self.num_envs
        dones = terminated | truncated
        infos = unbatch_info(info, n)
        if dones.any():
            finals = unbatch_info(info.get("final_info", {}), n)
            for i in np.flatnonzero(dones):
                infos[i] = {
                    **finals[i],
                    "terminal_observation": info["final_obs"][i],
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                }
        return obs, rewards.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def _envs(self, indices: VecEnvIndices) -> list[Any]:
        envs = getattr(self.venv, "envs", None)
        if envs is None:
            raise AttributeError(f"{type(self.venv).__name__} does not expose its envs")
        return [envs[i] for i in self._get_indices(indices)]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if getattr(self.venv, "envs", None) is None and hasattr(self.venv, "get_attr"):
            values = self.venv.get_attr(attr_name)  # e.g. from worker processes
            return [values[i] for i in self._get_indices(indices)]
        return [getattr(env, attr_name) for env in self._envs(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._envs(indices):
            setattr(env, attr_name, value)

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        return [
            getattr(env, method_name)(*method_args, **method_kwargs) for env in self._envs(indices)
        ]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [isinstance(env, wrapper_class) for env in self._envs(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        frames = self.venv.render()
        return [None] * self.num_envs if frames is None else list(frames)

    def _get_indices(self, indices: VecEnvIndices) -> Iterable[int]:
        if indices is None:
            return range(self.num_envs)
        if isinstance(indices, int):
            return [indices]
        return indices


def make_batched_vec_env(
    env_id: str,
    n_envs: int,
    seed: int,
    env_kwargs: dict[str, Any] | None = None,
    num_workers: int | None = None,
) -> VecEnv:
    """``n_envs`` robots of ``env_id``'s vector env over ``num_workers`` processes (default
    the usable CPUs; 1: in this process), seeded ``seed … seed + n_envs − 1``, as an SB3
    ``VecEnv`` with episode statistics (``VecMonitor``). The workers run each step's first
    controller tick while the policy computes its actions (``first_tick_ahead``), where the
    actions cannot reach that tick."""
    if n_envs < 1:
        raise ValueError(f"n_envs must be >= 1, got {n_envs}")
    kwargs = dict(env_kwargs or {})
    if num_workers is not None:
        kwargs["num_workers"] = num_workers
    kwargs.setdefault("first_tick_ahead", True)
    venv = gym.make_vec(
        env_id,
        num_envs=n_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **kwargs,
    )
    adapter = VectorEnvAdapter(venv)
    adapter.seed(seed)
    return VecMonitor(adapter)
