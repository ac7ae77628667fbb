"""Command-line helpers shared by ``train.py``, ``evaluate.py`` and the tools: env options given
as ``--env-kwargs`` and checked integer options, each bad value an argparse error (exit 2)."""

from __future__ import annotations

import argparse
import ast
import json
import sys
from collections.abc import Callable
from typing import Any

from lipgym.envs import make_config
from lipgym.errors import CheckpointError, ConfigError

__all__ = [
    "add_env_kwargs",
    "add_trust_pickle",
    "bounded_int",
    "env_kwargs_from_args",
    "parse_env_kwargs",
    "run_command",
]


def parse_env_kwargs(items: list[str] | None) -> dict[str, Any]:
    """``--env-kwargs '{"residual_scale": 0.05}'`` or ``--env-kwargs residual_scale=0.05 ...``:
    the env options as a dict (lists become tuples; ``true``/``false`` booleans; other values
    Python literals, else strings).

    Raises:
        ConfigError: not a JSON object, or an item that is not ``key=value``.
    """
    if not items:
        return {}
    if len(items) == 1 and items[0].lstrip().startswith("{"):
        try:
            out = json.loads(items[0])
        except json.JSONDecodeError as exc:
            raise ConfigError(f"--env-kwargs is not valid JSON: {exc}") from exc
        if not isinstance(out, dict):
            raise ConfigError(f"--env-kwargs JSON must be an object, got {type(out).__name__}")
    else:
        out = {}
        for item in items:
            k, sep, v = item.partition("=")
            if not sep or not k.strip():
                raise ConfigError(
                    f"--env-kwargs item {item!r} is not key=value (or give one JSON object)"
                )
            low = v.strip().lower()
            if low in ("true", "false"):
                out[k.strip()] = low == "true"
            else:
                try:
                    out[k.strip()] = ast.literal_eval(v)
                except (ValueError, SyntaxError):
                    out[k.strip()] = v
    return {k: tuple(v) if isinstance(v, list) else v for k, v in out.items()}


def add_env_kwargs(parser: argparse.ArgumentParser) -> None:
    """Add ``--env-kwargs`` (JSON or ``key=value`` items) to ``parser``."""
    parser.add_argument(
        "--env-kwargs",
        nargs="*",
        default=None,
        help="env options: key=value items (dotted for nested ones, e.g. "
        "controller=step-timing-dcm4 controller.stabilizer.dcm_gain=4.0) or one JSON object",
    )


def add_trust_pickle(parser: argparse.ArgumentParser) -> None:
    """Add ``--trust-pickle``: load pickle-based checkpoints (SB3 zips, VecNormalize pickles) of
    runs this machine did not write (they can run code when loaded)."""
    parser.add_argument(
        "--trust-pickle",
        action="store_true",
        help="load pickle-based checkpoints of runs this machine did not write; loading a "
        "pickle can run code from it (a checkpoint's safe files never need this)",
    )


def env_kwargs_from_args(
    parser: argparse.ArgumentParser, items: list[str] | None, base: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The parsed ``--env-kwargs``, checked against the env config on top of ``base`` (an env
    id's registered kwargs); a bad one is ``parser.error`` (exit 2) naming it."""
    try:
        kwargs = parse_env_kwargs(items)
        make_config(None, **{**(base or {}), **kwargs})
    except (ValueError, TypeError) as exc:
        parser.error(f"--env-kwargs: {exc}")
    return kwargs


def bounded_int(lo: int, hi: int | None = None, what: str = ""):
    """An argparse ``type``: an integer in ``[lo, hi]`` (``hi`` None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = None
        if value is None or value < lo or (hi is not None and value > hi):
            span = f">= {lo}" if hi is None else f"in [{lo}, {hi}]"
            extra = f" ({what})" if what else ""
            raise argparse.ArgumentTypeError(f"must be an integer {span}{extra}, got {text!r}")
        return value

    return parse


def run_command(main: Callable[[list[str] | None], Any], argv: list[str] | None = None) -> None:
    """``main(argv)`` as a script: a :class:`CheckpointError` (a missing, unreadable or unfit
    checkpoint) is a one-line error on stderr and exit status 2, like a bad option."""
    try:
        main(argv)
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
