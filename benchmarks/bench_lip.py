"""Timing and accuracy benchmarks of ``lipgym.lip`` (closed-form bounded CoM vs preview control).

Run ``python benchmarks/bench_lip.py [--quick]``. Every timing is measured with
``time.perf_counter`` around a loop of ``number`` calls, repeated ``repeats`` times with the
garbage collector off, after an untimed warm-up of ``number // 4`` calls. The table's ``value``
is the **median** over the repeats of the per-call time (the targets are checked on it);
``best`` is the fastest repeat. Times are per call (µs) or per sample (ns); errors in m. The
loops call through a lambda; that overhead is measured on its own and included in every row.

Plans: a sagittal walking ZMP of ``n`` footsteps of 0.3 m (``PiecewisePolynomial.from_levels``,
quintic 0.1 s transfers every 0.5 s after 1 s of rest), CoM height 0.8 m, ``com0 = 0``. The
preview controller (Kajita 2003, Q_e = 1, R = 1e-6) runs at dt = 5 ms. Its CoM is compared with
the closed form on the 6-step ZMP used by ``lipgym.figures.preview_vs_bounded``.
"""

from __future__ import annotations

import argparse
import gc
import itertools
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from lipgym.lip import BoundedCoM, PiecewisePolynomial, PreviewController, omega_from_height

HEIGHT = 0.8  # CoM height (m)
OMEGA = omega_from_height(HEIGHT)  # 1/s
DT = 0.005  # preview-control sample time (s)


@dataclass(frozen=True)
class Row:
    """One line of the table: ``value`` (median) and ``best`` in ``unit``; ``target`` or None."""

    name: str
    value: float
    unit: str
    target: float | None = None
    best: float | None = None

    @property
    def ok(self) -> str:
        if self.target is None:
            return "—"
        return "ok" if self.value <= self.target else "MISSED"


def time_per_call(fn: Callable[[], object], number: int, repeats: int) -> tuple[float, float]:
    """``(median, best)`` over ``repeats`` of the time per call of ``fn`` (s), ``number`` calls."""
    number, repeats = max(1, int(number)), max(1, int(repeats))
    per_call = []
    gc_was_on = gc.isenabled()
    gc.disable()
    try:
        for _ in range(max(1, number // 4)):  # warm-up, not timed
            fn()
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(number):
                fn()
            per_call.append((time.perf_counter() - t0) / number)
    finally:
        if gc_was_on:
            gc.enable()
    return statistics.median(per_call), min(per_call)


def footstep_levels(n_steps: int, step: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """ZMP levels (m) and transfer start times (s) of an ``n_steps`` walk."""
    return step * np.arange(n_steps + 1), 1.0 + 0.5 * np.arange(n_steps)


def build_plan(levels: np.ndarray, starts: np.ndarray) -> BoundedCoM:
    """The timed "plan": the ZMP piecewise polynomial and its bounded CoM (eq. 11–18)."""
    zmp = PiecewisePolynomial.from_levels(levels, starts, 0.1)
    return BoundedCoM(zmp, OMEGA, com0=0.0)


def bench_queries(number: int, repeats: int) -> list[Row]:
    """One-instant ``position(t)`` / ``state(t)`` (µs) and vectorised ``position`` (ns/sample)."""
    plan = build_plan(*footstep_levels(20))
    times = itertools.cycle(np.random.default_rng(0).uniform(0.0, 12.0, 4096).tolist())
    o_med, o_best = time_per_call(lambda: next(times), number, repeats)
    t_med, t_best = time_per_call(lambda: plan.position(next(times)), number, repeats)
    s_med, s_best = time_per_call(lambda: plan.state(next(times)), number, repeats)
    t_vec = np.linspace(0.0, 12.0, 100_000)
    v_med, v_best = time_per_call(lambda: plan.position(t_vec), max(1, number // 2000), repeats)
    return [
        Row("(timing-loop overhead, included below)", o_med * 1e6, "µs", None, o_best * 1e6),
        Row("BoundedCoM.position(t), scalar t", t_med * 1e6, "µs", 2.0, t_best * 1e6),
        Row("BoundedCoM.state(t), scalar t", s_med * 1e6, "µs", 2.0, s_best * 1e6),
        Row(
            "BoundedCoM.position(t), 1e5 samples",
            v_med / 1e5 * 1e9,
            "ns/sample",
            100.0,
            v_best / 1e5 * 1e9,
        ),
    ]


def bench_build(number: int, repeats: int) -> list[Row]:
    """Building a 20-footstep plan, with and without the ZMP construction (µs)."""
    levels, starts = footstep_levels(20)
    zmp = PiecewisePolynomial.from_levels(levels, starts, 0.1)
    b_med, b_best = time_per_call(lambda: build_plan(levels, starts), number, repeats)
    z_med, z_best = time_per_call(
        lambda: PiecewisePolynomial.from_levels(levels, starts, 0.1), number, repeats
    )
    c_med, c_best = time_per_call(lambda: BoundedCoM(zmp, OMEGA, com0=0.0), number, repeats)
    n = zmp.n_pieces
    return [
        Row(
            f"plan build, 20 steps ({n} pieces): ZMP + BoundedCoM",
            b_med * 1e6,
            "µs",
            100.0,
            b_best * 1e6,
        ),
        Row("  of which PiecewisePolynomial.from_levels", z_med * 1e6, "µs", None, z_best * 1e6),
        Row("  of which BoundedCoM(...) alone", c_med * 1e6, "µs", None, c_best * 1e6),
    ]


def walking_reference(
    dt: float = DT, t_end: float = 11.0
) -> tuple[PiecewisePolynomial, np.ndarray]:
    """The 6-step, 0.2 m ZMP of ``lipgym.figures.walking_zmp`` and the times sampling it."""
    zmp = PiecewisePolynomial.from_levels(0.2 * np.arange(7), 3.0 + 0.8 * np.arange(6), 0.15)
    return zmp, dt * np.arange(round(t_end / dt) + 1)


def bench_preview(
    number: int, repeats: int, previews: Sequence[float] = (1.0, 1.6, 2.5)
) -> list[Row]:
    """One ``PreviewController.step`` tick (µs, preview 1.6 s) and the CoM error vs closed form."""
    zmp, t = walking_reference()
    ref = zmp(t)
    ctrl = PreviewController(DT, HEIGHT, 1.6)
    padded = np.concatenate((ref, np.full(ctrl.n_preview, ref[-1])))
    windows = np.lib.stride_tricks.sliding_window_view(padded[1:], ctrl.n_preview)
    k = itertools.cycle(range(ref.size - 1))
    tick_med, tick_best = time_per_call(lambda: ctrl.step(windows[next(k)]), number, repeats)
    rows = [
        Row(
            "PreviewController.step, preview 1.6 s, dt 5 ms",
            tick_med * 1e6,
            "µs",
            None,
            tick_best * 1e6,
        )
    ]
    bounded = BoundedCoM(zmp, OMEGA, com0=0.0).position(t)
    for p in previews:
        com = PreviewController(DT, HEIGHT, p).simulate(ref)["com"]
        rows.append(
            Row(f"max |CoM preview {p} s - closed form|", float(np.abs(com - bounded).max()), "m")
        )
    return rows


def run(repeats: int = 11, scale: float = 1.0) -> list[Row]:
    """All benchmarks; ``scale`` multiplies the loop lengths (use tiny values to smoke-test)."""

    def n(base: int) -> int:
        return max(1, round(base * scale))

    rows = bench_queries(n(20_000), repeats) + bench_build(n(1_000), repeats)
    rows += bench_preview(n(20_000), repeats)
    tick = next(r for r in rows if r.name.startswith("PreviewController.step"))
    for q in ("state", "position"):
        inst = next(r for r in rows if r.name.startswith(f"BoundedCoM.{q}(t), scalar"))
        rows.append(Row(f"ratio preview tick / {q}(t) instant", tick.value / inst.value, "×"))
    return rows


def machine_line() -> str:
    """Python, numpy and platform versions, and the CPU count."""
    return (
        f"python {platform.python_version()} ({platform.python_implementation()}), numpy "
        f"{np.__version__}, {platform.system()} {platform.machine()}, {os.cpu_count()} CPUs, "
        f"processor: {platform.processor() or 'unknown'}"
    )


def format_table(rows: Sequence[Row]) -> str:
    """Plain-text table with aligned columns; ``value`` is the median, ``best`` the minimum."""
    head = ("name", "value", "best", "unit", "target", "ok?")
    body = [
        (
            r.name,
            f"{r.value:.4g}",
            "" if r.best is None else f"{r.best:.4g}",
            r.unit,
            "" if r.target is None else f"≤ {r.target:g}",
            r.ok,
        )
        for r in rows
    ]
    widths = [max(len(x[i]) for x in (head, *body)) for i in range(len(head))]
    lines = []
    for cells in (head, *body):
        parts = [
            cell.ljust(w) if i in (0, 3, 4) else cell.rjust(w)
            for i, (cell, w) in enumerate(zip(cells, widths, strict=True))
        ]
        lines.append("  ".join(parts).rstrip())
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> list[Row]:
    """Parse ``--quick``, run, print the machine line and the table; return the rows."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="3 repeats of 10x shorter loops")
    args = parser.parse_args(argv)
    repeats, scale = (3, 0.1) if args.quick else (11, 1.0)
    rows = run(repeats=repeats, scale=scale)
    print(machine_line())
    print(f"timings: median of {repeats} repeats (best also shown), time.perf_counter, gc off")
    print(format_table(rows))
    missed = [r.name.strip() for r in rows if r.ok == "MISSED"]
    print("all targets met" if not missed else "TARGET MISSED: " + "; ".join(missed))
    return rows


if __name__ == "__main__":
    main(sys.argv[1:])
