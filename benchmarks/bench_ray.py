"""Evaluation throughput: the local fork pool against Ray, on this machine.

    .venv/bin/python benchmarks/bench_ray.py             # pool vs local Ray, 2 CPUs (~4 min)
    .venv/bin/python benchmarks/bench_ray.py --scaling   # + a 2-CPU node vs two 1-CPU nodes

Each executor is a server process of its own, set up once (the Ray ones connected, their
workers started by a warm-up evaluation that is not counted) and then asked for the same
evaluation (``--checkpoint``, ``--suite``, ``--episodes``, seed 0) round by round, the order
rotating every round; the numbers are the evaluation's own wall time (``report["wall_s"]``:
loading the checkpoint, building the suite, every episode) and the episodes it ran. The
ratio is the Ray executor's throughput (episodes/s) over the pool's in the same round; every
evaluation must give the same results (their hash is compared). ``--scaling`` adds two Ray
clusters on 127.0.0.1 (:mod:`ray_cluster`): one node with 2 CPUs, and a head without CPUs
with two worker nodes of one CPU each (the tasks then cross nodes: the object store and the
scheduling between raylets). Ray's start-up (``ray.init`` here, the workers' first imports) is
reported apart: it is paid once per command, not per episode.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from ray_cluster import ENV, local_cluster

REPO = Path(__file__).resolve().parents[1]
CPUS = 2


def _serve(mode: str, args: argparse.Namespace) -> None:
    """A server: set up ``mode`` (``pool``, ``local`` or a Ray address), then one evaluation
    per ``run`` line on stdin, its timing as one ``BENCH {json}`` line on stdout."""
    from agents.evaluation import runner

    ray = None if mode == "pool" else mode
    t0 = time.perf_counter()
    if ray is not None:
        from agents.evaluation.ray_executor import connect

        connect(ray, CPUS)  # kept: every evaluation below runs on this connection
    print("BENCH " + json.dumps({"setup_s": time.perf_counter() - t0}), flush=True)
    for line in sys.stdin:
        if line.strip() != "run":
            break
        report = runner.evaluate(
            [args.checkpoint], suite=args.suite, episodes=args.episodes, workers=CPUS, ray=ray
        )
        results = json.dumps(report["results"], sort_keys=True, default=str)
        out = {
            "wall_s": report["wall_s"],
            "episodes": sum(r["episodes"] for r in report["results"]),
            "results_sha256": hashlib.sha256(results.encode()).hexdigest(),
            "executor": report["executor"],
        }
        print("BENCH " + json.dumps(out), flush=True)


class _Server:
    """A :func:`_serve` process and its stderr log."""

    def __init__(self, name: str, mode: str, args: argparse.Namespace, logs: Path) -> None:
        self.name = name
        cmd = [sys.executable, __file__, "--serve", mode, "--checkpoint", args.checkpoint]
        cmd += ["--suite", args.suite, "--episodes", str(args.episodes)]
        self.log = open(logs / f"{name.replace(' ', '_')}.log", "w")
        self.proc = subprocess.Popen(
            cmd, cwd=REPO, env=ENV, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
            stderr=self.log, text=True,
        )  # fmt: skip
        self.setup_s = self._read()["setup_s"]

    def _read(self) -> dict[str, Any]:
        for line in self.proc.stdout:
            if line.startswith("BENCH "):
                return json.loads(line[6:])
        raise RuntimeError(f"{self.name} ended: see {self.log.name}")

    def run(self) -> dict[str, Any]:
        self.proc.stdin.write("run\n")
        self.proc.stdin.flush()
        return self._read()

    def close(self) -> None:
        with contextlib.suppress(BrokenPipeError):
            self.proc.stdin.close()
        self.proc.wait(120)
        self.log.close()


def _bench(servers: list[_Server], rounds: int) -> dict[str, Any]:
    """A warm-up evaluation on each server, then ``rounds`` rounds in rotating order."""
    warm = {s.name: s.run() for s in servers}
    times: dict[str, list[float]] = {s.name: [] for s in servers}
    hashes = {s.name: {warm[s.name]["results_sha256"]} for s in servers}
    episodes = {s.name: warm[s.name]["episodes"] for s in servers}
    for r in range(rounds):
        k = r % len(servers)
        for s in servers[k:] + servers[:k]:
            out = s.run()
            times[s.name].append(out["wall_s"])
            hashes[s.name].add(out["results_sha256"])
            print(f"round {r + 1}: {s.name:<28} {out['wall_s']:7.2f} s", flush=True)
    return {
        "times_s": times,
        "warmup_s": {n: w["wall_s"] for n, w in warm.items()},
        "setup_s": {s.name: s.setup_s for s in servers},
        "episodes": episodes,
        "same_results": len(set().union(*hashes.values())) == 1,
        "executors": {n: w["executor"] for n, w in warm.items()},
    }


def _table(res: dict[str, Any], base: str) -> None:
    times, eps = res["times_s"], res["episodes"]
    heads = ("median s", "ep/s", "ratio", "setup s", "warm-up s")
    print(f"\n{'executor':<28} " + " ".join(f"{h:>9}" for h in heads))
    for name, ts in times.items():
        ratios = [b / t for b, t in zip(times[base], ts, strict=True)]
        print(
            f"{name:<28} {statistics.median(ts):9.2f} {eps[name] / statistics.median(ts):9.3f} "
            f"{statistics.median(ratios):9.3f} {res['setup_s'][name]:9.2f} "
            f"{res['warmup_s'][name]:9.2f}"
        )
    print(f"ratio: throughput over {base!r} (median of the per-round ratios)")
    print(f"the same results on every executor and round: {res['same_results']}")


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--checkpoint", default=str(REPO / "checkpoints" / "residual-ppo-dcm4"))
    p.add_argument("--suite", default="flat")
    p.add_argument("--episodes", type=int, default=4, help="per agent (3 agents, 1000 steps)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--scaling", action="store_true", help="also two clusters on 127.0.0.1")
    p.add_argument("--json", help="write the timings here")
    p.add_argument("--serve", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args.serve:
        _serve(args.serve, args)
        return {}
    with contextlib.ExitStack() as stack:
        logs = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="bench-ray-")))
        modes = [("pool (2 workers)", "pool"), ("ray local (2 CPUs)", "local")]
        if args.scaling:
            one = stack.enter_context(local_cluster(CPUS))
            two = stack.enter_context(local_cluster(0, (1, 1)))
            modes += [("ray 1 node x 2 CPUs", one), ("ray 2 nodes x 1 CPU", two)]
        servers = []
        for name, mode in modes:
            servers.append(_Server(name, mode, args, logs))
            stack.callback(servers[-1].close)
        res = _bench(servers, args.rounds)
    _table(res, modes[0][0])
    if args.scaling:
        a, b = modes[2][0], modes[3][0]
        ratio = statistics.median(
            x / y for x, y in zip(res["times_s"][a], res["times_s"][b], strict=True)
        )
        print(f"two 1-CPU nodes vs one 2-CPU node: throughput ratio {ratio:.3f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"args": vars(args), **res}, indent=2))
    return res


if __name__ == "__main__":
    main()
