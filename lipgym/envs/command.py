"""The walking command an episode of ``G1WalkEnv`` follows: its limits and its checks.

A command is 3 values in the robot's heading frame: ``vx`` (forward speed, m/s), ``vy`` (lateral
speed, positive to the left, m/s) and ``yaw_rate`` (turning rate, counter-clockwise seen from
above, rad/s), as :class:`lipgym.gait.Command`.

:data:`COMMAND_LIMITS` is what the controller supports: the bounds of the sampling ranges of
:class:`~lipgym.envs.config.WalkEnvConfig` (``vx_range`` within ``COMMAND_LIMITS["vx"]``, etc.)
and of a command given to ``reset(options={"command": (vx, vy, yaw_rate)})``.
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

import numpy as np

from lipgym.errors import ConfigError
from lipgym.gait import Command

__all__ = ["COMMAND_LIMITS", "COMMAND_UNITS", "command_from_option"]

COMMAND_LIMITS: MappingProxyType[str, tuple[float, float]] = MappingProxyType(
    {"vx": (-0.1, 0.6), "vy": (-0.2, 0.2), "yaw_rate": (-0.5, 0.5)}
)
"""Closed interval of each command component the controller supports (m/s, m/s, rad/s); the
config field of its sampling range is ``f"{name}_range"``. They are the walker's measured
envelope (plan-only on the registered preset, ``docs/walking.md``): forward 0.5 m/s for 60 s
on 20 of 20 seeds and 0.6 m/s, its edge, on 19 of 20 episodes of 20 s; sideways 0.2 m/s on 20
of 20 (0.21 m/s reached); turning in place 0.5 rad/s on 20 of 20; a random joystick within
these ranges (backward down to 0.1 m/s), redrawn every 3–5 s, walks 60 s on 20 of 20 seeds."""

COMMAND_UNITS: MappingProxyType[str, str] = MappingProxyType(
    {"vx": "m/s", "vy": "m/s", "yaw_rate": "rad/s"}
)

_SHAPE = "3 values (vx m/s, vy m/s, yaw rate rad/s)"


def command_from_option(value: Any, name: str = 'options["command"]') -> Command:
    """The :class:`Command` of a reset option ``(vx, vy, yaw_rate)``, checked.

    Args:
        value: 3 finite numbers (a sequence or an array of shape (3,)), each within
            :data:`COMMAND_LIMITS`.
        name: the option's name, for the messages.

    Raises:
        ConfigError (a ``ValueError``): naming ``name`` and the expected shape if ``value`` is
            not 3 numbers, or the component and its allowed range if one is non-finite or
            outside :data:`COMMAND_LIMITS`.
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be {_SHAPE}, got {value!r}") from None
    if arr.shape != (3,):
        raise ConfigError(f"{name} must be {_SHAPE}, got {value!r} (shape {arr.shape})")
    for key, v in zip(COMMAND_LIMITS, arr.tolist(), strict=True):
        lo, hi = COMMAND_LIMITS[key]
        unit = COMMAND_UNITS[key]
        if not math.isfinite(v):
            raise ConfigError(f"{name}: {key} must be finite, got {v} {unit}")
        if not lo <= v <= hi:
            raise ConfigError(
                f"{name}: {key} = {v:g} {unit} is outside the supported range "
                f"[{lo:g}, {hi:g}] {unit}"
            )
    return Command(*arr.tolist())
