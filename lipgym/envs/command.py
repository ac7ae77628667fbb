"""The walking command an episode of ``G1WalkEnv`` follows: its limits and its checks.

A command is 3 values in the robot's heading frame: ``vx`` (forward speed, m/s), ``vy`` (lateral
speed, positive to the left, m/s) and ``yaw_rate`` (turning rate, counter-clockwise seen from
above, rad/s), as :class:`lipgym.gait.Command`.

Two tables, for two questions:

- :data:`COMMAND_LIMITS` is what the env **accepts**: the bounds of the sampling ranges of
  :class:`~lipgym.envs.config.WalkEnvConfig` (``vx_range`` within ``COMMAND_LIMITS["vx"]``, etc.)
  and of a command given to ``reset(options={"command": (vx, vy, yaw_rate)})`` — the range
  pure-RL humanoid policies are commanded over. Within it, a command must also be one the
  env's controller can **plan** (:func:`lipgym.gait.cadence.check_plannable`: its footsteps'
  mean velocity is the command); one it cannot is refused with an error naming the gait limit,
  never clipped.
- :data:`PRIOR_ENVELOPE` is where the analytical controller alone (plan-only, the registered
  preset) is measured to **hold**; the registered env's default sampling ranges lie inside it.
  Past it lies what a residual policy is for (``evaluate.py --suite envelope`` measures there).
"""

from __future__ import annotations

import math
from types import MappingProxyType
from typing import Any

import numpy as np

from lipgym.errors import ConfigError
from lipgym.gait import Command

__all__ = [
    "COMMAND_LIMITS",
    "COMMAND_UNITS",
    "PRIOR_ENVELOPE",
    "command_from_option",
]

COMMAND_LIMITS: MappingProxyType[str, tuple[float, float]] = MappingProxyType(
    {"vx": (-0.3, 1.0), "vy": (-0.3, 0.3), "yaw_rate": (-1.0, 1.0)}
)
"""Closed interval of each command component the env accepts (m/s, m/s, rad/s); the config
field of its sampling range is ``f"{name}_range"``. The registered controller plans every
command in it (its step timing scheduled by speed, :mod:`lipgym.gait.cadence`); an older preset
with fixed step timing plans less, and says so."""

PRIOR_ENVELOPE: MappingProxyType[str, tuple[float, float]] = MappingProxyType(
    {"vx": (-0.1, 0.6), "vy": (-0.2, 0.2), "yaw_rate": (-0.5, 0.5)}
)
"""Closed interval of each command component where plan-only on the registered preset holds
(m/s, m/s, rad/s), as measured (``docs/walking.md``, ``docs/results.md``): forward 0.5 m/s
for 60 s on 20 of 20 seeds and 0.6 m/s, its edge, on 19 of 20 episodes of 20 s; sideways 0.2
m/s on 20 of 20 (0.21 m/s reached); turning in place 0.5 rad/s on 20 of 20; a random joystick
within these ranges (backward down to 0.1 m/s), redrawn every 3–5 s, walks 60 s on 20 of 20
seeds. Beyond it (the envelope suites: 0.7–1.0 m/s, sideways 0.3 m/s, turning 1 rad/s) plan-only
falls or falls short of the command."""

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
