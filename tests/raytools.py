"""Helpers of the Ray tests: a Ray head of their own on 127.0.0.1, the commands run against it,
and one of its worker processes killed mid-task.

Ray is never imported into the test process: the evaluations and studies run as commands (the
way CI and a user run them), so no test forks after Ray started threads here.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RAY = Path(sys.executable).with_name("ray")  # the venv's ray command

#: every command's environment: one auth token for the head and its clients (Ray turns token
#: authentication on by default), offscreen MuJoCo
ENV = {**os.environ, "RAY_AUTH_TOKEN": secrets.token_hex(32), "MUJOCO_GL": "egl"}


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Head:
    """A running Ray head: its address (``127.0.0.1:<port>``) and its ``ray start`` process."""

    address: str
    process: subprocess.Popen
    log: Path


@contextlib.contextmanager
def ray_head(num_cpus: int = 2, timeout_s: float = 90.0) -> Iterator[Head]:
    """``ray start --head --block`` on 127.0.0.1 with ``num_cpus`` CPUs, a free port and a
    temporary directory of its own; stopped after: SIGTERM to that ``ray start`` (it stops
    the processes it started), then SIGKILL to whatever of its process group is left."""
    port, tmp = free_port(), tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short socket paths
    log = Path(tmp) / "head.log"
    cmd = [
        str(RAY), "start", "--head", "--block", "--node-ip-address", "127.0.0.1",
        "--port", str(port), "--ray-client-server-port", str(free_port()),
        "--num-cpus", str(num_cpus), "--include-dashboard", "false",
        "--disable-usage-stats", "--temp-dir", tmp,
    ]  # fmt: skip
    with open(log, "w") as out:
        proc = subprocess.Popen(
            cmd, env=ENV, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        end = time.monotonic() + timeout_s
        while "Ray runtime started" not in log.read_text():
            if proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"ray start --head failed:\n{log.read_text()[-3000:]}")
            time.sleep(0.2)
        yield Head(f"127.0.0.1:{port}", proc, log)
    finally:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            pass
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # its own session: only what it started
        proc.wait()


def run(args: list[str], timeout_s: float = 240.0) -> subprocess.CompletedProcess:
    """``python ARGS`` in the repository with :data:`ENV`; its output shown if it fails."""
    res = subprocess.run(
        [sys.executable, *args], cwd=REPO, env=ENV, capture_output=True, text=True,
        timeout=timeout_s,
    )  # fmt: skip
    assert res.returncode == 0, f"{args} exited {res.returncode}:\n{res.stdout}\n{res.stderr}"
    return res


def _descendants(pid: int) -> list[int]:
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

    def __init__(self, head: Head, task: str, after_s: float = 0.5, timeout_s: float = 120.0):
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
            for pid in _descendants(self.head.process.pid):
                if _title(pid) != self.title:
                    seen.pop(pid, None)
                elif now - seen.setdefault(pid, now) >= self.after_s:
                    os.kill(pid, signal.SIGKILL)
                    self.killed = pid
                    return
            time.sleep(0.05)
