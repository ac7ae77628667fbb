"""Evaluation episodes: a fresh env, the agent's deterministic actions, the episode's sums.

:func:`run_episode` is the episode loop of the evaluation and its tools: the report's metrics
come from its sums (:func:`agents.evaluation.metrics.aggregate`), a tool that needs more of each
step (a push trace, video frames) gets every step through ``on_step``. :func:`run_episodes`
runs several episodes of one agent at once, one robot each of a batched vector env
(:class:`~lipgym.envs.G1WalkVectorEnv`): the same records as :func:`run_episode` of each, bit
for bit (the vector env's robots make the transitions of single envs; the policy sees each
robot's observation alone), in a fraction of the time. Both keep their sums in
:class:`EpisodeSums`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from agents.evaluation.env_factory import make_env
from agents.evaluation.loading import agent_policy
from agents.evaluation.scenarios import G
from lipgym.envs import G1WalkVectorEnv, make_config
from lipgym.metrics import path_length

if TYPE_CHECKING:
    from agents.evaluation.specs import AgentSpec

__all__ = ["EpisodeSums", "StepHook", "make_env", "run_episode", "run_episodes"]

#: called after every env step with ``(env, action, info)``: the env (its ``unwrapped`` holds
#: the controller and the MuJoCo data), the clipped action applied, the step's info
StepHook = Callable[[gym.Env, np.ndarray, dict[str, Any]], None]


class EpisodeSums:
    """What one episode adds up, step by step, into its record (:meth:`record`).

    Args:
        seed: the episode's env seed.
        env: the episode's env after its reset (the unwrapped :class:`G1WalkEnv`: its config,
            its simulation model and data, its pushes).
    """

    def __init__(self, seed: int, env: Any) -> None:
        self.seed, self.env = seed, env
        self.dt = env.config.control_dt
        self.mass_g = float(env.model.body_mass.sum()) * G
        self._leg = env.robot.leg_dof_adr
        self.coms: list[np.ndarray] = []
        self.n_steps, self.termination = 0, None
        self.sums = dict.fromkeys(("vel_sq", "com_sq", "zmp_sq", "energy_J", "abs_action"), 0.0)
        self.counts = dict.fromkeys(("vel", "com", "zmp", "action"), 0)
        self.delivered, self.command_speed = 0.0, 0.0

    def add(self, action: np.ndarray, info: dict[str, Any]) -> None:
        """One env step: the clipped ``action`` applied, the step's ``info``."""
        sums, counts = self.sums, self.counts
        self.n_steps += 1
        sums["abs_action"] += float(np.abs(action).sum())
        counts["action"] += action.size
        if "com" in info:  # an unstable step reports no measurements
            self.coms.append(np.asarray(info["com"][:2], dtype=float))
            err = np.asarray(info["velocity_avg"]) - np.asarray(info["command"][:2])
            sums["vel_sq"] += float(err @ err)
            counts["vel"] += 1
            e = self.coms[-1] - np.asarray(info["com_ref"])
            sums["com_sq"] += float(e @ e)
            counts["com"] += 1
            z = np.asarray(info["zmp"]) - np.asarray(info["zmp_ref"])
            if np.all(np.isfinite(z)):
                sums["zmp_sq"] += float(z @ z)
                counts["zmp"] += 1
            self.delivered = float(info.get("push_impulse_Ns", self.delivered))
            self.command_speed = float(np.hypot(*info["command"][:2]))
        d, leg = self.env.data, self._leg
        power = float(np.abs(d.qfrc_actuator[leg] * d.qvel[leg]).sum())
        if math.isfinite(power):  # not after an unstable step
            sums["energy_J"] += power * self.dt

    def end(self, terminated: bool, info: dict[str, Any]) -> None:
        """The episode ended (``terminated``, else truncated) with the step's ``info``."""
        self.termination = (info.get("termination") or "terminated") if terminated else None

    def record(self) -> dict[str, Any]:
        """The episode's record (see :func:`agents.evaluation.metrics.aggregate`)."""
        u, dt, coms, term = self.env, self.dt, self.coms, self.termination
        gait = u.config.controller.gait
        stride = 2 * (gait.single_support + gait.double_support)
        window = max(1, round(stride / dt))
        dist = path_length(np.array(coms), window) if coms else 0.0
        first = u.pushes.history[0] if u.pushes.history else None
        last = max(1, round(1.0 / dt))  # steps in the last second
        if len(coms) > last:  # planar CoM displacement over the last second (m/s)
            last_speed = float(np.hypot(*(coms[-1] - coms[-1 - last]))) / (last * dt)
        else:
            last_speed = 0.0
        return {
            "seed": self.seed,
            "survived": term is None,
            "termination": term,
            "steps": self.n_steps,
            "time_s": self.n_steps * dt,
            "distance_m": dist,
            "mass_g_N": self.mass_g,
            "push_delivered_Ns": self.delivered,
            "push_start_s": None if first is None else float(first.t_start),
            "last_second_speed_mps": last_speed,
            "command_speed_mps": self.command_speed,
            **self.sums,
            **{f"n_{k}": v for k, v in self.counts.items()},
        }


def _act(predict, normalize, obs: np.ndarray) -> np.ndarray:
    """The agent's deterministic action for one observation, clipped to [-1, 1] (float64)."""
    x = normalize(obs) if normalize is not None else obs
    action, _ = predict(x, deterministic=True)
    return np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)


def run_episode(
    spec: AgentSpec,
    env_id: str,
    overrides: dict[str, Any],
    seed: int,
    robot=None,
    frames: list | None = None,
    frame_every: int = 2,
    on_step: StepHook | None = None,
) -> dict[str, Any]:
    """Run one episode of ``spec`` in a fresh env seeded ``seed``; its sums (see
    :func:`agents.evaluation.metrics.aggregate`). With ``frames`` (a list) the env renders in
    ``rgb_array`` mode every ``frame_every`` steps into it; ``on_step`` sees every step."""
    env = make_env(env_id, overrides, robot, "rgb_array" if frames is not None else None)
    try:
        predict, normalize = agent_policy(spec, env)
        obs, _ = env.reset(seed=seed)
        episode = EpisodeSums(seed, env.unwrapped)
        while True:
            action = _act(predict, normalize, obs)
            obs, _, terminated, truncated, info = env.step(action)
            episode.add(action, info)
            if frames is not None and (episode.n_steps - 1) % frame_every == 0:
                frames.append(env.render())
            if on_step is not None:
                on_step(env, action, info)
            if terminated or truncated:
                episode.end(terminated, info)
                return episode.record()
    finally:
        env.close()


def run_episodes(
    spec: AgentSpec,
    env_id: str,
    overrides: list[dict[str, Any]],
    seeds: list[int],
    robot=None,
) -> list[dict[str, Any]]:
    """:func:`run_episode` of each ``(overrides[k], seeds[k])``, all at once: robot ``k`` of one
    :class:`~lipgym.envs.G1WalkVectorEnv` (in this process) per episode. The episodes' overrides
    may differ only in the perturbation and ``max_episode_steps`` (a push draw each); the
    records are those of :func:`run_episode`, in order."""
    from agents.training.vector_adapter import unbatch_info

    if len(overrides) != len(seeds) or not seeds:
        raise ValueError(
            f"overrides and seeds must be as long, >= 1, got {len(overrides)} and {len(seeds)}"
        )
    n = len(seeds)
    spec_env = gym.spec(env_id)
    registered = dict(spec_env.kwargs or {})
    configs, limits = [], []
    for ov in overrides:
        ov = dict(ov)
        limits.append(ov.pop("max_episode_steps", spec_env.max_episode_steps))
        configs.append(make_config(None, **{**registered, **ov}))
    venv = G1WalkVectorEnv(
        n,
        config=configs,
        robot=robot,
        autoreset_mode="Disabled",
        num_threads=1,
        max_episode_steps=limits,
    )
    try:
        predict, normalize = agent_policy(spec, venv.envs[0])
        obs, _ = venv.reset(seed=list(seeds))
        episodes = [EpisodeSums(s, env) for s, env in zip(seeds, venv.envs, strict=True)]
        running = np.ones(n, dtype=bool)
        actions = np.zeros((n, venv.action_size))
        while running.any():
            live = np.flatnonzero(running).tolist()
            for k in live:
                actions[k] = _act(predict, normalize, obs[k])
            obs, _, terminated, truncated, info = venv.step(actions)
            rows = unbatch_info(info, n)
            for k in live:
                episodes[k].add(actions[k], rows[k])
                if terminated[k] or truncated[k]:
                    episodes[k].end(bool(terminated[k]), rows[k])
                    running[k] = False
        return [e.record() for e in episodes]
    finally:
        venv.close()
