"""One evaluation episode: a fresh env, the agent's deterministic actions, the episode's sums.

:func:`run_episode` is the one episode loop of the evaluation and its tools: the report's
metrics come from its sums (:func:`agents.evaluation.metrics.aggregate`), a tool that needs more
of each step (a push trace, video frames) gets every step through ``on_step``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np

from agents.evaluation.scenarios import G
from lipgym.metrics import path_length

if TYPE_CHECKING:
    from agents.evaluation.specs import AgentSpec

__all__ = ["StepHook", "make_env", "run_episode"]

#: called after every env step with ``(env, action, info)``: the env (its ``unwrapped`` holds
#: the controller and the MuJoCo data), the clipped action applied, the step's info
StepHook = Callable[[gym.Env, np.ndarray, dict[str, Any]], None]


def make_env(env_id: str, overrides: dict[str, Any], robot=None, render_mode=None) -> gym.Env:
    """``gym.make(env_id, **overrides)`` without the env checker, on a loaded ``robot``."""
    kwargs = {} if robot is None else {"robot": robot}
    return gym.make(
        env_id, render_mode=render_mode, disable_env_checker=True, **kwargs, **overrides
    )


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
    from agents.evaluation.loading import agent_policy

    env = make_env(env_id, overrides, robot, "rgb_array" if frames is not None else None)
    try:
        predict, normalize = agent_policy(spec, env)
        u = env.unwrapped
        cfg, dt = u.config, u.config.control_dt
        obs, _ = env.reset(seed=seed)
        mass_g = float(u.model.body_mass.sum()) * G
        leg = u.robot.leg_dof_adr
        coms, n_steps, term = [], 0, None
        sums = dict.fromkeys(("vel_sq", "com_sq", "zmp_sq", "energy_J", "abs_action"), 0.0)
        counts = dict.fromkeys(("vel", "com", "zmp", "action"), 0)
        delivered, command_speed = 0.0, 0.0
        while True:
            x = normalize(obs) if normalize is not None else obs
            action, _ = predict(x, deterministic=True)
            action = np.clip(np.asarray(action, dtype=np.float64).reshape(-1), -1.0, 1.0)
            obs, _, terminated, truncated, info = env.step(action)
            n_steps += 1
            sums["abs_action"] += float(np.abs(action).sum())
            counts["action"] += action.size
            if frames is not None and (n_steps - 1) % frame_every == 0:
                frames.append(env.render())
            if on_step is not None:
                on_step(env, action, info)
            if "com" in info:  # an unstable step reports no measurements
                coms.append(np.asarray(info["com"][:2], dtype=float))
                err = np.asarray(info["velocity_avg"]) - np.asarray(info["command"][:2])
                sums["vel_sq"] += float(err @ err)
                counts["vel"] += 1
                e = coms[-1] - np.asarray(info["com_ref"])
                sums["com_sq"] += float(e @ e)
                counts["com"] += 1
                z = np.asarray(info["zmp"]) - np.asarray(info["zmp_ref"])
                if np.all(np.isfinite(z)):
                    sums["zmp_sq"] += float(z @ z)
                    counts["zmp"] += 1
                delivered = float(info.get("push_impulse_Ns", delivered))
                command_speed = float(np.hypot(*info["command"][:2]))
            d = u.data
            power = float(np.abs(d.qfrc_actuator[leg] * d.qvel[leg]).sum())
            if math.isfinite(power):  # not after an unstable step
                sums["energy_J"] += power * dt
            if terminated or truncated:
                term = (info.get("termination") or "terminated") if terminated else None
                break
        stride = 2 * (cfg.controller.gait.single_support + cfg.controller.gait.double_support)
        window = max(1, round(stride / dt))
        dist = path_length(np.array(coms), window) if coms else 0.0
        first = u.pushes.history[0] if u.pushes.history else None
        last = max(1, round(1.0 / dt))  # steps in the last second
        if len(coms) > last:  # planar CoM displacement over the last second (m/s)
            last_speed = float(np.hypot(*(coms[-1] - coms[-1 - last]))) / (last * dt)
        else:
            last_speed = 0.0
        return {
            "seed": seed,
            "survived": term is None,
            "termination": term,
            "steps": n_steps,
            "time_s": n_steps * dt,
            "distance_m": dist,
            "mass_g_N": mass_g,
            "push_delivered_Ns": delivered,
            "push_start_s": None if first is None else float(first.t_start),
            "last_second_speed_mps": last_speed,
            "command_speed_mps": command_speed,
            **sums,
            **{f"n_{k}": v for k, v in counts.items()},
        }
    finally:
        env.close()
