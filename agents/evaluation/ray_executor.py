"""Evaluation episodes as Ray tasks, on a Ray instance started here or on a cluster.

Imported only for an evaluation with ``ray=`` (``evaluate.py --ray [ADDRESS]``); without it
nothing of Ray is imported. The run's context (scenarios, agents, seed, env options) goes to
the object store once (``ray.put``), with each checkpoint's files as bytes: the safe files
(``<stem>.safetensors`` + ``<stem>.json``) or, for a pickle-based checkpoint that was allowed,
its SB3 zip and VecNormalize pickle. A worker process fetches the context on its first task,
writes the files into a temporary directory of its own and loads the robot model itself, so
no worker reads the driver's filesystem. Each task runs one episode through the same
:func:`agents.evaluation.runner._run_job` as the local pool, with one torch thread: the
records are those of ``workers=1`` for the same seeds.

Fault handling is Ray's: a task whose worker process dies (killed, out of memory, a node
lost) is retried up to ``max_retries`` times. Every attempt first registers itself with a
small actor (its job and process id), so the report counts the attempts and names the
episodes that were retried; each job's record is taken from exactly one finished attempt.
"""

from __future__ import annotations

import contextlib
import dataclasses
import os
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import ray
from ray.exceptions import RayTaskError

from agents.evaluation.specs import AgentSpec
from agents.training.checkpoints import vecnormalize_path
from agents.training.safe_checkpoint import has_safe, safe_paths
from agents.versions import versions

__all__ = ["DEFAULT_RETRIES", "LOCAL", "RayJobs", "checkpoint_files", "connect", "ray_jobs"]

#: ``ray=LOCAL`` starts a Ray instance on this machine (``ray.init(address="local")``)
LOCAL = "local"

#: Ray's retries of a task whose worker process died (Ray's own default is 3 as well)
DEFAULT_RETRIES = 3

#: the packages whose versions must be the driver's on every worker (the same results)
_SAME_VERSIONS = ("lipgym", "numpy", "gymnasium", "mujoco", "stable_baselines3", "torch")

_WORKER: dict[str, Any] = {}  # in a worker process: the context it has materialized


def checkpoint_files(spec: AgentSpec) -> dict[str, bytes]:
    """``{file name: bytes}`` of what loading ``spec`` reads: its safe files where they
    exist, else its SB3 zip and the VecNormalize pickle beside it (named
    ``<stem>_vecnormalize.pkl``, where the loader looks first); {} for plan-only."""
    if spec.path is None:
        return {}
    path = Path(spec.path)
    if has_safe(path):
        return {p.name: p.read_bytes() for p in safe_paths(path)}
    out = {path.name: path.read_bytes()}
    npath = vecnormalize_path(path)
    if npath.exists():
        out[f"{path.stem}_vecnormalize.pkl"] = npath.read_bytes()
    return out


def connect(address: str, num_cpus: int) -> tuple[bool, dict[str, Any]]:
    """Connect this process to Ray: ``address`` :data:`LOCAL` starts an instance here with
    ``num_cpus`` CPUs, any other (``auto``, ``HOST:PORT``, ``ray://HOST:PORT``) joins that
    cluster with all of its CPUs; an already initialized connection is used as it is.

    Returns:
        ``(owned, description)``: whether this call started the connection (the caller then
        shuts it down) and ``{"address", "nodes", "cpus"}`` of the cluster.
    """
    owned = not ray.is_initialized()
    if owned:
        if address == LOCAL:  # its workers at the local pool's priority (Ray's default: nice
            # 15, which yields the CPU to every other process on the machine)
            ray.init(
                address=LOCAL,
                num_cpus=num_cpus,
                include_dashboard=False,
                _system_config={"worker_niceness": 0},
            )
        else:
            ray.init(address=address)
    nodes = [n for n in ray.nodes() if n.get("Alive")]
    cpus = float(ray.cluster_resources().get("CPU", 0.0))
    if cpus < 1:
        raise RuntimeError(f"the Ray cluster at {address!r} has no CPU to run episodes on")
    return owned, {"address": address, "nodes": len(nodes), "cpus": cpus}


@ray.remote(num_cpus=0)
class _Attempts:
    """Every task attempt, registered as it starts: ``{job: [(pid, node id), ...]}``."""

    def __init__(self) -> None:
        self.starts: dict[tuple, list[tuple[int, str]]] = {}

    def begin(self, job: tuple, pid: int, node: str) -> None:
        self.starts.setdefault(tuple(job), []).append((pid, node))

    def all(self) -> dict[tuple, list[tuple[int, str]]]:
        return self.starts


def _materialize(key: str, context: dict[str, Any]) -> None:
    """Set this worker's :mod:`runner` state from ``context``: its checkpoint files written
    into a temporary directory, the agents pointing there, the robot loaded here."""
    from agents.evaluation import runner
    from agents.evaluation.loading import init_worker
    from lipgym.robots import G1, load_model

    want, here = context["versions"], versions()
    differ = {k: (want.get(k), here.get(k)) for k in _SAME_VERSIONS if want.get(k) != here.get(k)}
    if differ:
        raise RuntimeError(
            "this Ray worker's packages differ from the driver's (driver, worker): "
            f"{differ}; install the same lipgym environment on every node"
        )
    old = _WORKER.pop("dir", None)
    if old is not None:
        old.cleanup()
    tmp = tempfile.TemporaryDirectory(prefix="lipgym-eval-")
    agents = []
    for i, (spec, files) in enumerate(zip(context["agents"], context["files"], strict=True)):
        if spec.path is None:
            agents.append(spec)
            continue
        folder = Path(tmp.name) / str(i)
        folder.mkdir()
        for name, data in files.items():
            (folder / name).write_bytes(data)
        npath = folder / f"{Path(spec.path).stem}_vecnormalize.pkl"
        agents.append(
            dataclasses.replace(
                spec,
                path=str(folder / Path(spec.path).name),
                vecnormalize=str(npath) if spec.vecnormalize else None,
            )
        )
    init_worker()  # one torch thread (the local pool's), no model loaded yet
    runner._STATE.update(
        robot=load_model(G1),
        seed=context["seed"],
        env_kwargs=context["env_kwargs"],
        max_steps=context["max_steps"],
        scenarios=context["scenarios"],
        agents=agents,
    )
    _WORKER.update(key=key, dir=tmp)


def _episode(key: str, boxed: list, attempts, job: tuple) -> tuple[dict[str, Any], int]:
    """One job ``(agent, scenario, level, index)`` of the context in ``boxed[0]`` (an
    object ref, fetched once per worker and run); ``(its record, this worker's pid)``.

    A plain function of this module, made a task below: Ray's pickler then sends it by
    reference, so the worker runs this module's own function and sees its :data:`_WORKER`.
    (A function defined under ``@ray.remote`` is sent by value, with a copy of the globals
    it names: its ``_WORKER`` would stay empty, and every task would set its context up
    again, the robot and the policies reloaded for every episode.)"""
    pid = os.getpid()
    ray.get(attempts.begin.remote(job, pid, ray.get_runtime_context().get_node_id()))
    if _WORKER.get("key") != key:
        _materialize(key, ray.get(boxed[0]))
    from agents.evaluation import runner

    return runner._run_job(job), pid


_episode_task = ray.remote(num_cpus=1)(_episode)


class RayJobs:
    """Runs lists of evaluation jobs as Ray tasks (the runner's executor interface:
    ``records = run(jobs)``), one episode a task, records in job order."""

    def __init__(self, state: dict[str, Any], progress, retries: int = DEFAULT_RETRIES) -> None:
        agents = state["agents"]
        context = {
            "seed": state["seed"],
            "env_kwargs": state["env_kwargs"],
            "max_steps": state["max_steps"],
            "scenarios": state["scenarios"],
            "agents": agents,
            "files": [checkpoint_files(a) for a in agents],
            "versions": versions(),
        }
        self.key = uuid.uuid4().hex
        self.ref = ray.put(context)
        self.attempts = _Attempts.remote()
        self.progress, self.retries, self.tasks = progress, retries, 0
        self.info: dict[str, Any] = {}  # the report's executor, once the run has ended

    def __call__(self, jobs: list[tuple]) -> list[dict[str, Any]]:
        self.progress.total += len(jobs)
        task = _episode_task.options(max_retries=self.retries, retry_exceptions=False)
        refs = [task.remote(self.key, [self.ref], self.attempts, job) for job in jobs]
        self.tasks += len(refs)
        index = {ref: i for i, ref in enumerate(refs)}
        out: list[dict[str, Any] | None] = [None] * len(refs)
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                try:
                    rec, _ = ray.get(ref)
                except RayTaskError as exc:  # the task's own exception, as its type
                    raise exc.as_instanceof_cause() from None
                out[index[ref]] = rec
                self.progress.step()
        return out  # type: ignore[return-value]

    def describe(self, cluster: dict[str, Any]) -> dict[str, Any]:
        """The report's ``executor``: the cluster, the tasks, their attempts and retries."""
        starts = ray.get(self.attempts.all.remote())
        retried = [
            {"job": list(job), "attempts": len(s), "pids": [p for p, _ in s]}
            for job, s in sorted(starts.items(), key=lambda kv: repr(kv[0]))
            if len(s) > 1
        ]
        return {
            "kind": "ray",
            **cluster,
            "max_retries": self.retries,
            "tasks": self.tasks,
            "attempts": sum(len(s) for s in starts.values()),
            "retries": sum(len(s) - 1 for s in starts.values()),
            "retried": retried,
        }


@contextlib.contextmanager
def ray_jobs(
    state: dict[str, Any], address: str, workers: int, progress, retries: int = DEFAULT_RETRIES
) -> Iterator[RayJobs]:
    """A :class:`RayJobs` on the Ray instance :func:`connect` gives (``workers`` CPUs for a
    local one); its ``info`` (the report's ``executor``) is set when the block ends."""
    owned, cluster = connect(address, workers)
    try:
        jobs = RayJobs(state, progress, retries)
        yield jobs
        jobs.info = jobs.describe(cluster)
    finally:
        if owned:
            ray.shutdown()
