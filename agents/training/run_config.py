"""What a training run records about itself in ``config.json``: its settings, the package
versions and git commit, its schedule, and how it ended."""

from __future__ import annotations

import datetime
import subprocess
import traceback
from pathlib import Path
from typing import Any

__all__ = [
    "EVAL_OVERRIDES",
    "SCHEDULE_DEFAULTS",
    "git_commit",
    "mark_crashed",
    "now",
]

#: checkpoint and evaluation schedule of a run (env steps; episodes), unless given
SCHEDULE_DEFAULTS = {"checkpoint_freq": 50_000, "eval_freq": 25_000, "eval_episodes": 3}

#: the training's fixed-seed evaluation walks straight ahead at 0.25 m/s
EVAL_OVERRIDES = {"vx_range": (0.25, 0.25), "vy_range": (0.0, 0.0), "yaw_rate_range": (0.0, 0.0)}


def now() -> str:
    """The local time, ISO format to the second."""
    return datetime.datetime.now().isoformat(timespec="seconds")


def git_commit() -> str | None:
    """The commit of the checkout ``agents`` is installed from (None outside git)."""
    try:
        return subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
            cwd=Path(__file__).resolve().parent,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def mark_crashed(config: dict[str, Any], exc: BaseException) -> None:
    """Record in ``config`` that the run ended with ``exc`` (``status: "crashed"`` and the
    exception with its traceback under ``crash``)."""
    config["status"] = "crashed"
    config["crash"] = {
        "at": now(),
        "error": f"{type(exc).__name__}: {exc}",
        "traceback": "".join(traceback.format_exception(exc)),
    }
