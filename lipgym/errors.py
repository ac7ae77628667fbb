"""The exceptions a user of lipgym catches.

Both derive from ``ValueError`` (bad input), so code that catches ``ValueError`` keeps working:

- :class:`ConfigError`: an option of the env, controller or a tool that has a wrong name, type or
  value; the message names the option and its allowed range.
- :class:`CheckpointError`: a checkpoint (or a file of one) that cannot be used: missing,
  unreadable, corrupt, crashed, or made for another env; the message names the file.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

__all__ = ["CheckpointError", "ConfigError", "check_fields"]


class ConfigError(ValueError):
    """An option with a wrong name, type or value (the message names it and the allowed range)."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, unreadable, corrupt, crashed, or made for
    another env (the message names the file)."""


def check_fields(
    obj: object,
    names: Iterable[str],
    positive: bool = False,
    prefix: str = "",
    optional: bool = False,
) -> None:
    """:class:`ConfigError` unless every field ``names`` of ``obj`` is finite and ``>= 0``
    (``> 0`` with ``positive``; ``None`` too with ``optional``); the message names ``prefix +
    name`` and the value."""
    for name in names:
        v = getattr(obj, name)
        if optional and v is None:
            continue
        if not (math.isfinite(v) and (v > 0 if positive else v >= 0)):
            bound = "> 0" if positive else ">= 0"
            what = "None or finite" if optional else "finite"
            raise ConfigError(f"{prefix}{name} must be {what} and {bound}, got {v}")
