"""The exceptions a user of lipgym catches.

Both derive from ``ValueError`` (bad input), so code that catches ``ValueError`` keeps working:

- :class:`ConfigError`: an option of the env, controller or a tool that has a wrong name, type or
  value; the message names the option and its allowed range.
- :class:`CheckpointError`: a checkpoint (or a file of one) that cannot be used: missing,
  unreadable, corrupt, crashed, or made for another env; the message names the file.
"""

from __future__ import annotations

__all__ = ["CheckpointError", "ConfigError"]


class ConfigError(ValueError):
    """An option with a wrong name, type or value (the message names it and the allowed range)."""


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, unreadable, corrupt, crashed, or made for
    another env (the message names the file)."""
