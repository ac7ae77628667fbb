"""Acceptance benchmark of the plan-only walking controller (flat ground, many seeds).

    python benchmarks/bench_walk.py [--seeds 20] [--workers 2] [--quick] [--json out.json]
        [--push] [--only NAME ...] [--presets stance-yaw,sidestep]

Every run starts standing in the crouch (the seed perturbs the initial joint state), walks with
the command for the scenario's duration, then stops and stands for 2 s; a run survives if it
never falls; the joystick case redraws the command every 3–5 s within
:data:`lipgym.walk_scenario.JOYSTICK_RANGES` (:func:`lipgym.walk.joystick_commands`, each seed
its own schedule). The table gives, per
scenario, survivals over seeds and the means of the metrics of :class:`lipgym.walk.WalkResult`;
the acceptance lines check them against the issue's figures.
``--push`` adds the push-recovery sweep of ``benchmarks/bench_push.py``. ``--presets`` runs every
scenario on each controller preset (:mod:`lipgym.control.presets`), the runs of one seed side by
side in the same worker pool, and prints each preset's controller cost as a ratio of the first's.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from dataclasses import dataclass
from multiprocessing import get_context

import numpy as np

from lipgym.control import DEFAULT_PRESET, controller_preset
from lipgym.robots import G1, load_model
from lipgym.walk import WalkScenario, joystick_commands, simulate_walk
from lipgym.walk_scenario import JOYSTICK_RANGES


@dataclass(frozen=True)
class Case:
    """A named scenario family run over seeds."""

    name: str
    speed: float
    duration: float
    lateral: float = 0.0
    yaw_rate: float = 0.0
    joystick: bool = False  # a random command every 3–5 s within JOYSTICK_RANGES (the seed's own)


CASES = (
    Case("forward 0.1 m/s, 60 s", 0.1, 60.0),
    Case("forward 0.25 m/s, 60 s", 0.25, 60.0),
    Case("forward 0.3 m/s, 60 s", 0.3, 60.0),
    Case("forward 0.5 m/s, 30 s", 0.5, 30.0),
    Case("forward 0.5 m/s, 60 s", 0.5, 60.0),
    Case("turn 0.2 rad/s, 30 s", 0.1, 30.0, yaw_rate=0.2),
    Case("turn 0.4 rad/s, 30 s", 0.1, 30.0, yaw_rate=0.4),
    Case("turn in place 0.5 rad/s", 0.0, 30.0, yaw_rate=0.5),
    Case("lateral 0.1 m/s, 30 s", 0.0, 30.0, lateral=0.1),
    Case("lateral 0.2 m/s, 30 s", 0.0, 30.0, lateral=0.2),
    Case("joystick, 60 s", 0.0, 60.0, joystick=True),
)

_ROBOT = None


def _init() -> None:
    global _ROBOT
    _ROBOT = load_model(G1)


def _run(args: tuple[Case, int, str]) -> dict:
    case, seed, preset = args
    scenario = WalkScenario(
        speed=case.speed,
        lateral=case.lateral,
        yaw_rate=case.yaw_rate,
        duration=case.duration,
        stand=2.0,
        seed=seed,
        commands=joystick_commands(case.duration, seed, **JOYSTICK_RANGES) if case.joystick else (),
    )
    res = simulate_walk(scenario, _ROBOT, controller_preset(preset))
    return {"case": case.name, "seed": seed, "preset": preset, **res.metrics()}


def run_cases(
    cases, seeds: int, workers: int, presets: tuple[str, ...] = (DEFAULT_PRESET,)
) -> list[dict]:
    jobs = [(c, s, p) for c in cases for s in range(seeds) for p in presets]
    if workers <= 1:
        _init()
        return [_run(j) for j in jobs]
    with get_context("fork").Pool(workers, initializer=_init) as pool:
        return pool.map(_run, jobs, chunksize=1)


def summarize(rows: list[dict]) -> list[dict]:
    out = []
    for name in dict.fromkeys(r["case"] for r in rows):
        rs = [r for r in rows if r["case"] == name]
        ok = [r for r in rs if not r["fell"]]
        out.append(
            {
                "case": name,
                "survived": len(ok),
                "seeds": len(rs),
                "fall_times_s": [r["fall_time_s"] for r in rs if r["fell"]],
                "com_rms_m": float(np.mean([r["com_rms_m"] for r in rs])),
                "zmp_inside_fraction": 1.0
                - float(np.nanmean([r["zmp_outside_fraction"] for r in rs])),
                "zmp_rms_m": float(np.mean([r["zmp_rms_m"] for r in rs])),
                "mean_speed_mps": float(np.mean([r["mean_speed_mps"] for r in ok]))
                if ok
                else float("nan"),
                "max_torque_ratio": float(np.max([r["max_torque_ratio"] for r in rs])),
                "controller_us_per_20ms": float(
                    np.median([r["controller_us_per_20ms"] for r in rs])
                ),
                "realtime_factor": float(np.median([r["realtime_factor"] for r in rs])),
            }
        )
    return out


def acceptance(summary: list[dict]) -> list[tuple[str, str, str, bool]]:
    """(level, what, measured, ok) lines of the issue's acceptance figures."""
    by = {s["case"]: s for s in summary}
    lines = []

    def surv(name: str, need: int, level: str) -> None:
        if name in by:
            s = by[name]
            ok = s["survived"] * 20 >= need * s["seeds"]
            lines.append(
                (level, f"{name}: ≥ {need}/20 survive", f"{s['survived']}/{s['seeds']}", ok)
            )

    surv("forward 0.1 m/s, 60 s", 20, "must")
    surv("forward 0.25 m/s, 60 s", 20, "must")
    surv("turn 0.2 rad/s, 30 s", 20, "must")
    surv("forward 0.3 m/s, 60 s", 20, "target")
    surv("forward 0.5 m/s, 30 s", 18, "target")
    surv("turn 0.4 rad/s, 30 s", 20, "target")
    surv("lateral 0.1 m/s, 30 s", 20, "target")
    surv("forward 0.5 m/s, 60 s", 20, "must")  # the walker's envelope (speed and terrain)
    surv("lateral 0.2 m/s, 30 s", 20, "must")
    surv("turn in place 0.5 rad/s", 20, "must")
    surv("joystick, 60 s", 20, "must")
    for name, command in (("forward 0.5 m/s, 60 s", 0.5), ("lateral 0.2 m/s, 30 s", 0.2)):
        if name in by:  # surviving is not enough: the walk reaches its command
            v = by[name]["mean_speed_mps"]
            ok = v >= 0.9 * command
            lines.append(("must", f"{name}: ≥ 90 % of the speed", f"{v:.3f} m/s", ok))
    if "forward 0.3 m/s, 60 s" in by:
        rms = by["forward 0.3 m/s, 60 s"]["com_rms_m"]
        lines.append(("must", "CoM RMS ≤ 1.5 cm at 0.3 m/s", f"{100 * rms:.2f} cm", rms <= 0.015))
    if "forward 0.25 m/s, 60 s" in by:
        s = by["forward 0.25 m/s, 60 s"]
        rms, inside = s["com_rms_m"], s["zmp_inside_fraction"]
        lines.append(("must", "CoM vs plan RMS ≤ 3 cm", f"{100 * rms:.2f} cm", rms <= 0.03))
        lines.append(("target", "CoM vs plan RMS ≤ 2 cm", f"{100 * rms:.2f} cm", rms <= 0.02))
        lines.append(("must", "ZMP inside ≥ 95 %", f"{100 * inside:.2f} %", inside >= 0.95))
        lines.append(("target", "ZMP inside ≥ 98 %", f"{100 * inside:.2f} %", inside >= 0.98))
        us, rtf = s["controller_us_per_20ms"], s["realtime_factor"]
        lines.append(("must", "controller ≤ 1 ms per 20 ms", f"{us:.0f} µs", us <= 1000))
        lines.append(("target", "controller ≤ 400 µs per 20 ms", f"{us:.0f} µs", us <= 400))
        lines.append(("must", "simulation ≥ 10× real time", f"{rtf:.1f}×", rtf >= 10))
    return lines


def format_report(summary: list[dict], lines) -> str:
    head = (
        f"{'scenario':<26}{'survived':>9}{'CoM RMS':>9}{'ZMP in':>8}{'ZMP RMS':>9}"
        f"{'speed':>8}{'torque':>8}{'µs/20ms':>9}{'RT×':>6}"
    )
    out = [head, "-" * len(head)]
    for s in summary:
        out.append(
            f"{s['case']:<26}{s['survived']:>5}/{s['seeds']:<3}"
            f"{100 * s['com_rms_m']:>7.2f}cm{100 * s['zmp_inside_fraction']:>7.1f}%"
            f"{100 * s['zmp_rms_m']:>7.2f}cm{s['mean_speed_mps']:>8.3f}"
            f"{s['max_torque_ratio']:>8.2f}{s['controller_us_per_20ms']:>9.0f}"
            f"{s['realtime_factor']:>6.1f}"
        )
        if s["fall_times_s"]:
            falls = ", ".join(f"{t:.1f}" for t in s["fall_times_s"])
            out.append(f"{'':<26}falls at (s): {falls}")
    out.append("")
    for level, what, measured, ok in lines:
        out.append(f"{level:<7}{what:<42}{measured:>12}   {'ok' if ok else 'MISSED'}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--quick", action="store_true", help="3 seeds, 10 s runs (a smoke run)")
    p.add_argument("--only", nargs="*", help="scenario name prefixes to run")
    p.add_argument("--push", action="store_true", help="also run the push-recovery sweep")
    p.add_argument("--json", help="write all rows and the summary here")
    p.add_argument(
        "--presets",
        default=DEFAULT_PRESET,
        help=f"controller presets, comma-separated (default: {DEFAULT_PRESET}, the registered one)",
    )
    args = p.parse_args(argv)
    presets = tuple(x.strip() for x in args.presets.split(",") if x.strip())
    try:
        for name in presets:
            controller_preset(name)
    except ValueError as e:
        p.error(str(e))
    cases = list(CASES)
    if args.only:
        cases = [c for c in cases if any(c.name.startswith(o) for o in args.only)]
    seeds = args.seeds
    if args.quick:
        seeds = min(seeds, 3)
        cases = [dataclasses.replace(c, duration=10.0) for c in cases]
    t0 = time.perf_counter()
    rows = run_cases(cases, seeds, args.workers, presets)
    result: dict = {"rows": rows, "summary": {}}
    for name in presets:
        summary = summarize([r for r in rows if r["preset"] == name])
        lines = acceptance(summary) if not args.quick else []
        print(f"\nplan-only controller ({name}), {seeds} seeds, {args.workers} workers")
        print(format_report(summary, lines))
        result["summary"][name] = summary
    if len(presets) > 1:
        first = {s["case"]: s for s in result["summary"][presets[0]]}
        print(f"\ncontroller µs per 20 ms, median, relative to {presets[0]} (same seeds)")
        for name in presets[1:]:
            for s in result["summary"][name]:
                base = first[s["case"]]["controller_us_per_20ms"]
                us = s["controller_us_per_20ms"]
                print(f"  {name:<18}{s['case']:<26}{us:>7.0f} / {base:>5.0f} µs = {us / base:.2f}×")
    if args.push:
        import bench_push

        result["push"] = bench_push.main(["--json", "/dev/null"] if not args.quick else ["--quick"])
    print(f"\nwall time {time.perf_counter() - t0:.0f} s")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=2)
    return result


if __name__ == "__main__":
    main(sys.argv[1:])
