"""Push-recovery benchmark of the plan-only walking controller (``lipgym.walk.simulate_walk``).

Run ``python benchmarks/bench_push.py [--trials 20] [--quick] [--json curves.json]
[--settings off on per-tick] [--directions x -x y -y]``. The full run (20 trials, 3 settings,
4 directions, ~1800 walks) took 15 min on one core of the development machine; ``--quick``
(12 trials, 0.5 N·s bisection) took 8 min and agreed within 0.5 N·s in the sagittal plane.
Survival depends mostly on the push phase (early forward and late backward pushes are the hard
ones), so the 50 % point depends on the mix of phases: with 8 trials (phases 10 % and 50 % only)
it lands on a plateau and reads 2–4 N·s higher in the sagittal plane than with 20.

The protocol (trials, survival criterion, settings, the 50 % search) is described and
implemented in ``benchmarks/push_protocol.py``; this script runs it for the chosen directions
and settings, prints the table and writes the curves.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import sys
import time
from collections.abc import Sequence
from dataclasses import asdict

# push_protocol sits next to this file: importable when this runs as a script (Python looks
# in the script's folder first) and under pytest (pyproject.toml's pythonpath)
from push_protocol import (
    DIRECTIONS,
    GROUPS,
    PHASES,
    PHYSICS_DT,
    PUSH_DURATION,
    SPEED,
    STEPS,
    SURVIVE_AFTER,
    Level,
    Search,
    Trial,
    TrialResult,
    impulse_at_50,
    make_trials,
    run_trial,
    single_supports,
    survival,
    unpushed_check,
)

from lipgym.robots import G1, load_model

__all__ = [
    "PHASES",
    "PHYSICS_DT",
    "STEPS",
    "Level",
    "Search",
    "Trial",
    "TrialResult",
    "format_table",
    "impulse_at_50",
    "main",
    "make_trials",
    "run_trial",
    "single_supports",
    "survival",
    "unpushed_check",
]


SETTINGS = {  # name: (step_adjust, per_tick)
    "off": (False, False),
    "on": (True, False),
    "per-tick": (True, True),
}
SETTING_TITLES = {
    "off": "step adjust off",
    "on": "on (touchdown)",
    "per-tick": "on (every tick)",
}


def format_table(searches: Sequence[Search], n_trials: int, speed: float) -> str:
    """Direction × step adjustment → impulse at 50 % survival, plus the sagittal/lateral rows."""
    by = {(s.direction, s.setting): s for s in searches}
    settings = [k for k in SETTINGS if any(s.setting == k for s in searches)]

    def cell(s: Search | None) -> str:
        if s is None:
            return "—"
        lo, hi = s.bracket
        if math.isfinite(s.impulse_50_Ns):
            return f"{s.impulse_50_Ns:5.2f} [{lo:g}, {hi:g}]"
        return f"n/a [{lo:g}, {hi:g}]"

    head = f"{'direction':<20}" + "".join(f"{SETTING_TITLES[k]:>24}" for k in settings)
    lines = [
        f"impulse (N·s) at 50 % survival, {n_trials} trials, {speed:g} m/s, "
        f"push {PUSH_DURATION:g} s at the pelvis, survive {SURVIVE_AFTER:g} s",
        "value [highest level with >= 50 % survival, lowest with < 50 %]",
        head,
        "-" * len(head),
    ]
    labels = {"x": "x (forward)", "-x": "-x (backward)", "y": "y (left)", "-y": "-y (right)"}
    for d in DIRECTIONS:
        if any((d, k) in by for k in settings):
            lines.append(
                f"{labels[d]:<20}" + "".join(f"{cell(by.get((d, k))):>24}" for k in settings)
            )
    for group, dirs in GROUPS.items():
        row = f"{group + ' (weaker)':<20}"
        for k in settings:
            vals = [by[(d, k)].impulse_50_Ns for d in dirs if (d, k) in by]
            row += f"{min(vals):>24.2f}" if len(vals) == len(dirs) else f"{'—':>24}"
        lines.append(row)
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> list[Search]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--trials", type=int, default=None, help="trials per level (default 20)")
    p.add_argument(
        "--quick", action="store_true", help="12 trials (phases 10/30/50 %%), bisect to 0.5 N·s"
    )
    p.add_argument("--speed", type=float, default=SPEED, help="walking speed (m/s)")
    p.add_argument("--directions", nargs="+", choices=DIRECTIONS, default=list(DIRECTIONS))
    p.add_argument(
        "--settings",
        nargs="+",
        choices=list(SETTINGS),
        default=list(SETTINGS),
        help="off; on = the controller as it is (adjusts at touchdown); per-tick = "
        "StepAdjuster.update every control tick (re-targets the swing foot)",
    )
    p.add_argument("--tol", type=float, default=None, help="bisection tolerance (N·s)")
    p.add_argument("--json", help="write the curves to this JSON file")
    p.add_argument("--quiet", action="store_true", help="no per-level progress lines")
    args = p.parse_args(argv)
    n = args.trials if args.trials is not None else (12 if args.quick else 20)
    tol = args.tol if args.tol is not None else (0.5 if args.quick else 0.25)
    log = None if args.quiet else (lambda s: print(s, flush=True))
    robot = load_model(G1)
    trials = make_trials(n, args.speed, dt=float(robot.model.opt.timestep))
    wall0 = time.perf_counter()
    unpushed = {}
    for k in args.settings:
        sa, pt = SETTINGS[k]
        lv = unpushed_check(sa, trials, robot, speed=args.speed, per_tick=pt)
        unpushed[k] = lv
        if log:
            log(f"no push, {k}: {lv.survived}/{lv.trials} survive")
    searches = []
    for d in args.directions:
        for k in args.settings:
            sa, pt = SETTINGS[k]
            searches.append(
                impulse_at_50(d, sa, trials, robot, speed=args.speed, tol=tol, log=log, per_tick=pt)
            )
    wall = time.perf_counter() - wall0
    print()
    print(format_table(searches, n, args.speed))
    delivered = [
        (r.delivered_Ns, lv.impulse_Ns) for s in searches for lv in s.curve for r in lv.results
    ]
    worst = max((abs(a - b) for a, b in delivered), default=0.0)
    print(f"delivered impulse: max |push_delivered_Ns − nominal| = {worst:.2e} N·s")
    n_unpushed = sum(lv.trials for lv in unpushed.values())
    print(f"runs: {len(delivered)} pushed + {n_unpushed} unpushed, wall {wall:.0f} s")
    if args.json:
        out = {
            "protocol": {
                "speed_mps": args.speed,
                "trials": [asdict(t) for t in trials],
                "push_duration_s": PUSH_DURATION,
                "survive_after_s": SURVIVE_AFTER,
                "tol_Ns": tol,
            },
            "platform": f"python {platform.python_version()}, {platform.system()}",
            "wall_s": wall,
            "unpushed": {k: asdict(v) for k, v in unpushed.items()},
            "searches": [
                {**s.table_row(), "curve": [asdict(lv) for lv in s.curve]} for s in searches
            ],
        }
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return searches


if __name__ == "__main__":
    main(sys.argv[1:])
