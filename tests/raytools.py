"""Helpers of the Ray tests: the commands run against a Ray head of their own (127.0.0.1,
:mod:`ray_cluster`), and one of its worker processes killed mid-task.

Ray is never imported into the test process: the evaluations and studies run as commands (the
way CI and a user run them), so no test forks after Ray started threads here.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from ray_cluster import ENV, Node, ray_node

__all__ = ["ENV", "REPO", "Node", "WorkerKiller", "descendants", "ray_node", "run"]

REPO = Path(__file__).resolve().parents[1]


def run(args: list[str], timeout_s: float = 240.0) -> subprocess.CompletedProcess:
    """``python ARGS`` in the repository with :data:`ENV`; its output shown if it fails."""
    res = subprocess.run(
        [sys.executable, *args], cwd=REPO, env=ENV, capture_output=True, text=True,
        timeout=timeout_s,
    )  # fmt: skip
    assert res.returncode == 0, f"{args} exited {res.returncode}:\n{res.stdout}\n{res.stderr}"
    return res


def descendants(pid: int) -> list[int]:
    """The processes below ``pid`` (Linux ``/proc``)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _title(pid: int) -> str:
    with contextlib.suppress(OSError):
        return (Path("/proc") / str(pid) / "cmdline").read_bytes().split(b"\0")[0].decode()
    return ""


class WorkerKiller(threading.Thread):
    """Kills (SIGKILL) one worker process of ``head`` once it has run the task ``task`` for
    ``after_s`` seconds (Ray titles a busy worker ``ray::<task>``); ``killed`` its pid."""

    def __init__(self, head: Node, task: str, after_s: float = 0.5, timeout_s: float = 120.0):
        super().__init__(daemon=True)
        self.head, self.title = head, f"ray::{task}"
        self.after_s, self.timeout_s = after_s, timeout_s
        self.killed: int | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        seen: dict[int, float] = {}
        end = time.monotonic() + self.timeout_s
        while not self.stop.is_set() and time.monotonic() < end:
            now = time.monotonic()
            for pid in descendants(self.head.process.pid):
                if _title(pid) != self.title:
                    seen.pop(pid, None)
                elif now - seen.setdefault(pid, now) >= self.after_s:
                    os.kill(pid, signal.SIGKILL)
                    self.killed = pid
                    return
            time.sleep(0.05)
