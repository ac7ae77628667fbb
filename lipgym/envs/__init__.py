"""Gymnasium environments: the G1 walking on the bounded LIP plan with a residual action.

Registered ids (``import lipgym`` registers them):

- ``lipgym/G1Walk-v0``: flat ground, a velocity command per episode, 50 Hz, 1000 steps.
- ``lipgym/G1WalkPush-v0``: the same with random pushes, domain randomization (friction, link
  masses, torso mass, PD gains), one-tick actuator latency and observation noise.

``gym.make(id, **overrides)`` sets :class:`WalkEnvConfig` fields (see :func:`make_config`), except
``max_episode_steps``, which Gymnasium itself takes for a ``TimeLimit`` wrapper (it truncates
there all the same). Rendering: ``"rgb_array"`` works offscreen (``MUJOCO_GL=egl``); ``"human"``
needs a display, so Gymnasium's ``check_env`` needs ``skip_render_check=True`` on a headless
machine (it makes an env of every declared render mode).
"""

from __future__ import annotations

import gymnasium as gym

from lipgym.envs.config import PerturbationConfig, RewardWeights, WalkEnvConfig, make_config
from lipgym.envs.observation import ObservationLayout
from lipgym.envs.walk_env import G1WalkEnv

__all__ = [
    "ENV_IDS",
    "G1WalkEnv",
    "ObservationLayout",
    "PerturbationConfig",
    "RewardWeights",
    "WalkEnvConfig",
    "make_config",
    "register_envs",
]

PUSH_PERTURBATION = PerturbationConfig(push=True, randomize=True, latency=True)

ENV_IDS = ("lipgym/G1Walk-v0", "lipgym/G1WalkPush-v0")


def register_envs() -> None:
    """Register the lipgym ids with Gymnasium (idempotent)."""
    if "lipgym/G1Walk-v0" not in gym.registry:
        gym.register(id="lipgym/G1Walk-v0", entry_point="lipgym.envs.walk_env:G1WalkEnv")
    if "lipgym/G1WalkPush-v0" not in gym.registry:
        gym.register(
            id="lipgym/G1WalkPush-v0",
            entry_point="lipgym.envs.walk_env:G1WalkEnv",
            kwargs={"perturbation": PUSH_PERTURBATION, "obs_noise": 1.0},
        )
