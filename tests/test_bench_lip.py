"""Smoke test of benchmarks/bench_lip.py: its functions run with tiny loops (no timing asserts)."""

from __future__ import annotations

import math

import pytest


@pytest.fixture(scope="module")
def bench():
    import bench_lip  # benchmarks/ is on pytest's pythonpath (pyproject.toml)

    return bench_lip


def test_time_per_call_counts_calls(bench):
    calls = []
    median, best = bench.time_per_call(lambda: calls.append(1), number=3, repeats=2)
    assert len(calls) == 1 + 3 * 2  # one warm-up call, then 2 repeats of 3
    assert 0.0 <= best <= median


def test_run_tiny_and_table(bench):
    rows = bench.run(repeats=1, scale=1e-6)
    names = [r.name for r in rows]
    assert any(n.startswith("BoundedCoM.position(t), scalar") for n in names)
    assert any(n.startswith("plan build, 20 steps") for n in names)
    assert sum(n.startswith("max |CoM preview") for n in names) == 3
    assert all(math.isfinite(r.value) and r.value >= 0 for r in rows)
    assert {r.ok for r in rows} <= {"ok", "MISSED", "—"}
    # the accuracy rows do not depend on the loop lengths: a longer preview is closer
    errs = [r.value for r in rows if r.name.startswith("max |CoM preview")]
    assert errs[0] > errs[1] > errs[2]
    table = bench.format_table(rows)
    lines = table.splitlines()
    assert lines[0].split()[:2] == ["name", "value"]
    assert len(lines) == len(rows) + 2
    assert "python" in bench.machine_line() and "CPUs" in bench.machine_line()


def test_main_quick_prints_table(bench, capsys, monkeypatch):
    real_run = bench.run
    monkeypatch.setattr(bench, "run", lambda repeats, scale: real_run(repeats=1, scale=1e-6))
    rows = bench.main(["--quick"])
    out = capsys.readouterr().out
    assert "numpy" in out and "median of 3 repeats" in out
    assert "BoundedCoM.state(t)" in out and len(rows) > 10
    assert ("all targets met" in out) != ("TARGET MISSED" in out)
