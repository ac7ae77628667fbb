"""Gymnasium environments: the G1 walking on the bounded LIP plan with a residual action.

Registered ids (``import lipgym`` registers them):

- ``lipgym/G1Walk-v0``: flat ground, a velocity command per episode, 50 Hz, 1000 steps, on the
  controller preset :data:`lipgym.control.DEFAULT_PRESET` (``cadence``).
- ``lipgym/G1WalkPush-v0``: the same with random pushes, domain randomization (friction, link
  masses, torso mass, PD gains), one-tick actuator latency (``latency=1``) and observation
  noise.
- the same two on each other controller preset (:mod:`lipgym.control.presets`):
  ``lipgym/G1WalkClassic-v0`` (the controller registered before ``quick-recovery``: 0.8 s steps,
  fixed footsteps), ``lipgym/G1WalkStepAdjust-v0``, ``lipgym/G1WalkStepTiming-v0``,
  ``lipgym/G1WalkStepTimingDCM4-v0``, ``lipgym/G1WalkRecovery-v0``,
  ``lipgym/G1WalkQuickRecovery-v0``, ``lipgym/G1WalkCrossOver-v0`` (registered before
  ``sidestep``), ``lipgym/G1WalkSwingZMP-v0``, ``lipgym/G1WalkStanceYaw-v0``,
  ``lipgym/G1WalkSidestep-v0`` (registered before ``cadence``) and their
  ``G1WalkPush...`` twins (:data:`PRESET_ENV_IDS`).

``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point", **overrides)`` gives
the batched vector env: N robots with one batched controller per group, one group per worker
process (:class:`G1WalkWorkersVectorEnv`, ``num_workers`` default the usable CPUs) or all in
this process (:class:`G1WalkVectorEnv`, ``num_workers=1``); the same transitions as N single
envs seeded ``seed … seed + N − 1``.

``gym.make(id, **overrides)`` sets :class:`WalkEnvConfig` fields (see :func:`make_config`), except
``max_episode_steps``, which Gymnasium itself takes for a ``TimeLimit`` wrapper (it truncates
there all the same). Rendering: ``"rgb_array"`` works offscreen (``MUJOCO_GL=egl``); ``"human"``
needs a display, so Gymnasium's ``check_env`` needs ``skip_render_check=True`` on a headless
machine (it makes an env of every declared render mode).
"""

from __future__ import annotations

import gymnasium as gym

from lipgym.control import CONTROLLER_PRESETS, DEFAULT_PRESET
from lipgym.envs.config import PerturbationConfig, RewardWeights, WalkEnvConfig, make_config
from lipgym.envs.observation import ObservationLayout
from lipgym.envs.vector_env import G1WalkVectorEnv
from lipgym.envs.vector_factory import make_vector_env
from lipgym.envs.vector_workers import G1WalkWorkersVectorEnv
from lipgym.envs.walk_env import G1WalkEnv
from lipgym.errors import ConfigError

__all__ = [
    "ENV_IDS",
    "PRESET_ENV_IDS",
    "G1WalkEnv",
    "G1WalkVectorEnv",
    "G1WalkWorkersVectorEnv",
    "ObservationLayout",
    "PerturbationConfig",
    "RewardWeights",
    "WalkEnvConfig",
    "env_id_for",
    "make_config",
    "make_vector_env",
    "register_envs",
]

PUSH_PERTURBATION = PerturbationConfig(push=True, randomize=True, latency=1)

#: the id suffix of each controller preset but the default: ``lipgym/G1Walk<suffix>-v0``
_PRESET_SUFFIX = {
    "classic": "Classic",
    "step-adjust": "StepAdjust",
    "step-timing": "StepTiming",
    "step-timing-dcm4": "StepTimingDCM4",
    "recovery": "Recovery",
    "quick-recovery": "QuickRecovery",
    "cross-over": "CrossOver",
    "swing-zmp": "SwingZMP",
    "stance-yaw": "StanceYaw",
    "sidestep": "Sidestep",
}

#: env id → (controller preset, pushes and randomization on)
PRESET_ENV_IDS: dict[str, tuple[str, bool]] = {
    "lipgym/G1Walk-v0": (DEFAULT_PRESET, False),
    "lipgym/G1WalkPush-v0": (DEFAULT_PRESET, True),
    **{
        f"lipgym/G1Walk{push}{suffix}-v0": (preset, bool(push))
        for preset, suffix in _PRESET_SUFFIX.items()
        for push in ("", "Push")
    },
}
ENV_IDS = tuple(PRESET_ENV_IDS)


def env_id_for(preset: str, push: bool = False) -> str:
    """The registered id of controller preset ``preset`` (with pushes or without)."""
    for env_id, spec in PRESET_ENV_IDS.items():
        if spec == (preset, push):
            return env_id
    raise ConfigError(f"preset must be one of {sorted(CONTROLLER_PRESETS)}, got {preset!r}")


def register_envs() -> None:
    """Register the lipgym ids with Gymnasium (idempotent)."""
    for env_id, (preset, push) in PRESET_ENV_IDS.items():
        if env_id in gym.registry:
            continue
        kwargs: dict = {}
        if push:
            kwargs.update(perturbation=PUSH_PERTURBATION, obs_noise=1.0)
        kwargs["controller"] = preset
        gym.register(
            id=env_id,
            entry_point="lipgym.envs.walk_env:G1WalkEnv",
            vector_entry_point="lipgym.envs.vector_factory:make_vector_env",
            kwargs=kwargs,
        )
