"""Ray clusters on this machine, for the benchmarks and the tests: a head and worker nodes on
127.0.0.1, each a ``ray start --block`` process of its own, stopped when the block ends.

Ray turns token authentication on by default: every node and every command run against them
gets the one token in :data:`ENV` (``RAY_AUTH_TOKEN``), none is written to ``~/.ray``.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

__all__ = ["ENV", "RAY", "Node", "free_port", "local_cluster", "ray_node"]

RAY = Path(sys.executable).with_name("ray")  # the venv's ray command

#: the environment of the nodes and of the commands run against them; the nodes' workers at
#: nice 0 (Ray's default, 15, yields the CPU to every other process on the machine)
ENV = {
    **os.environ,
    "RAY_AUTH_TOKEN": secrets.token_hex(32),
    "RAY_worker_niceness": "0",
    "MUJOCO_GL": "egl",
}


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class Node:
    """A running Ray node: the cluster's address (``127.0.0.1:<port>``), its ``ray start``
    process and log."""

    address: str
    process: subprocess.Popen
    log: Path


@contextlib.contextmanager
def ray_node(num_cpus: int, head: str | None = None, timeout_s: float = 90.0) -> Iterator[Node]:
    """A Ray node with ``num_cpus`` CPUs on 127.0.0.1: the head of a new cluster (a free port,
    a temporary directory of its own) or, with ``head`` (its address), a worker node joining
    it. Stopped after: SIGTERM to its ``ray start`` (which stops what it started), then
    SIGKILL to whatever of its process group (its own session) is left, and its temporary
    directory removed."""
    tmp = tempfile.mkdtemp(prefix="ray", dir="/tmp")  # short: Ray's socket paths live in it
    log = Path(tmp) / "node.log"
    cmd = [str(RAY), "start", "--block", "--node-ip-address", "127.0.0.1"]
    cmd += ["--num-cpus", str(num_cpus), "--disable-usage-stats"]
    if head is None:
        address = f"127.0.0.1:{free_port()}"
        cmd += ["--head", "--port", address.rsplit(":", 1)[1], "--include-dashboard", "false"]
        cmd += ["--ray-client-server-port", str(free_port()), "--temp-dir", tmp]
    else:
        address = head
        cmd += ["--address", head]
    with open(log, "w") as out:
        proc = subprocess.Popen(
            cmd, env=ENV, stdout=out, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        end = time.monotonic() + timeout_s
        while "Ray runtime started" not in log.read_text():
            if proc.poll() is not None or time.monotonic() > end:
                raise RuntimeError(f"{' '.join(cmd)} failed:\n{log.read_text()[-3000:]}")
            time.sleep(0.2)
        yield Node(address, proc, log)
    finally:
        proc.send_signal(signal.SIGTERM)
        with contextlib.suppress(subprocess.TimeoutExpired):
            proc.wait(60)
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        shutil.rmtree(tmp, ignore_errors=True)


@contextlib.contextmanager
def local_cluster(head_cpus: int, worker_cpus: tuple[int, ...] = ()) -> Iterator[str]:
    """A head with ``head_cpus`` CPUs and one worker node per entry of ``worker_cpus``, all on
    this machine; the cluster's address, once every node has joined."""
    with contextlib.ExitStack() as stack:
        head = stack.enter_context(ray_node(head_cpus))
        for cpus in worker_cpus:
            stack.enter_context(ray_node(cpus, head=head.address))
        yield head.address
