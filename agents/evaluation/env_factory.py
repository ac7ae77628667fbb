"""The evaluation's env: a registered id made with its overrides, on a loaded robot."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

__all__ = ["make_env"]


def make_env(env_id: str, overrides: dict[str, Any], robot=None, render_mode=None) -> gym.Env:
    """``gym.make(env_id, **overrides)`` without the env checker, on a loaded ``robot``."""
    kwargs = {} if robot is None else {"robot": robot}
    return gym.make(
        env_id, render_mode=render_mode, disable_env_checker=True, **kwargs, **overrides
    )
