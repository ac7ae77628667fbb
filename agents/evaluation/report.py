"""Evaluation output: the terminal table (rich), CSV and plots.

    python -m agents.evaluation.report REPORT.json [--plot DIR] [--csv out.csv]
        [--pair AGENT OTHER_REPORT OTHER_AGENT [--pair-scenario push-0.5]]

draws the plots (and the CSV) of a stored ``evaluate.py --json`` report again, without running
an episode. The terminal report lists, after the tables, each push benchmark's J50 lines (every
swept scenario: ``push``, ``push-0.5``), the pooled survival figures (the standard mismatch
scenarios', the envelope's), the scenarios skipped and those an agent could not plan.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.compare import paired_across
from agents.evaluation.formatting import format_result, format_value
from agents.evaluation.push_report import plot_push_benchmark, push_lines
from agents.evaluation.scenarios import METRICS


def print_report(report: dict[str, Any], console=None) -> None:
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    if console is None:
        console = Console()
        if not console.is_terminal:  # a pipe or a file: wide enough for the whole table
            console = Console(width=160)
    table = Table(
        title=f"suite {report['suite']}, seed {report['seed']}, "
        f"{report['episodes_per_scenario']} episodes (per push level)"
    )
    cols = [
        ("agent", "agent"),
        ("scenario", "scenario"),
        ("episodes", "eps"),
        ("survival_rate", "survival"),
        ("distance_m", "dist m"),
        ("vel_rms_mps", "vel rms"),
        ("com_rms_m", "CoM rms m"),
        ("zmp_rms_m", "ZMP rms m"),
        ("push_impulse_50_Ns", "J50 N·s"),
        ("cost_of_transport", "CoT"),
        ("mean_abs_residual", "|a|"),
    ]
    for _, head in cols:
        table.add_column(head, justify="left" if head in ("agent", "scenario") else "right")
    for r in report["results"]:
        table.add_row(*(escape(format_result(r, k)) for k, _ in cols))
    console.print(table)
    rows = report.get("vs_plan_only") or []
    if rows:
        vs = Table(title="vs plan-only (same scenarios and seeds)")
        heads = ("agent", "scenario", "metric", "plan-only", "agent value", "target", "met", "diff")
        for head in heads:
            vs.add_column(head)
        for r in rows:
            met = {True: "[green]yes[/]", False: "[red]no[/]", None: "—"}[r["met"]]
            cells = (
                r["agent"],
                r["scenario"],
                r["metric"],
                r.get("plan_only_text", format_value(r["plan_only"])),
                r.get("value_text", format_value(r["value"])),
            )
            vs.add_row(*(escape(c) for c in cells), escape(r["target"]), met, r.get("noise") or "—")
        console.print(vs)
    for line in push_lines(report):
        console.print(escape(line))
    for p in report.get("pooled") or []:
        lo, hi = p["survival_ci"]
        console.print(
            escape(
                f"{p['agent']} {p['scenario']}: survival {100 * p['survival_rate']:.0f} % "
                f"[{100 * lo:.0f}, {100 * hi:.0f}] over {p['episodes']} episodes "
                f"({', '.join(p['scenarios'])})"
            )
        )
    for r in report["results"]:
        if "survival_curve" in r and "push_outcome" not in r:
            pts = "  ".join(f"{c['impulse_Ns']:g}:{c['survival']:.2f}" for c in r["survival_curve"])
            by_dir = r.get("push_impulse_50_by_direction_Ns") or {}
            j50 = ", ".join(f"{k} {format_value(v)}" for k, v in by_dir.items())
            tail = f"  (J50 by direction N·s: {j50})" if j50 else ""
            console.print(escape(f"{r['agent']} {r['scenario']} survival by N·s  {pts}{tail}"))
    for s in report["skipped"]:
        console.print(f"[yellow]skipped {escape(s['scenario'])}[/]: {escape(s['reason'])}")
    for u in report.get("not_plannable") or []:
        console.print(
            f"[yellow]not plannable {escape(u['scenario'])}[/] for {escape(u['agent'])}: "
            f"{escape(u['reason'])}"
        )
    for agent, diffs in report["config_mismatches"].items():
        for d in diffs:
            text = (
                f"{agent}: {d['field']} trained {d['trained']!r}, evaluated {d['evaluated']!r} "
                f"({', '.join(d['scenarios'])})"
            )
            console.print(f"[yellow]config mismatch[/] {escape(text)}")
    console.print(f"wall {report['wall_s']:.1f} s, {report['workers']} worker(s)")


def write_csv(report: dict[str, Any], path: str | Path) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["agent", "scenario", "episodes", *METRICS])
        for r in report["results"]:
            w.writerow(
                [
                    r["agent"],
                    r["scenario"],
                    r["episodes"],
                    *("" if r.get(k) is None else r[k] for k in METRICS),
                ]
            )


#: baseline names of reports written before the baselines were named by their controller preset
_LEGACY_BASELINES = {
    "plan-only+step-adjust": "plan-only(step-adjust)",
    "plan-only+step-adjust(step_timing=True,timing_lateral=False)": "plan-only(step-timing)",
    "plan-only+step-adjust(stabilizer.dcm_gain=4.0,step_timing=True,timing_lateral=False)": (
        "plan-only(step-timing-dcm4)"
    ),
}


def short_label(agent: str) -> str:
    """A figure's label for an agent of a report: a checkpoint by its run directory (without
    ``/final_model``), a baseline by its controller preset."""
    agent = _LEGACY_BASELINES.get(agent, agent)
    return agent.removesuffix("/final_model")


def legend_below(fig, ax, max_columns: int = 3, fontsize: float = 8) -> None:
    """One legend for ``fig`` below its panels, with ``ax``'s entries (curves stay uncovered;
    save with ``bbox_inches="tight"`` to keep it in the image)."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(
        handles,
        labels,
        loc="upper center",
        bbox_to_anchor=(0.5, 0.0),
        ncol=max(1, min(len(labels), max_columns)),
        fontsize=fontsize,
        frameon=False,
    )


def write_plots(report: dict[str, Any], out: str | Path) -> list[Path]:
    """The push benchmarks' figures (:func:`~agents.evaluation.push_report.plot_push_benchmark`,
    one pair per swept scenario), ``push_survival.png`` (the fixed-phase sweeps: survival vs
    impulse per agent, one panel per push scenario) and
    ``speed_tracking.png`` (per commanded speed: the speed reached, the stride velocity error,
    survival with its 95 % interval, CoM RMS against the plan and the cost of transport), for
    the scenarios that ran; agents by :func:`short_label`, legends below the panels."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    written += plot_push_benchmark(report, out, short_label)
    push = [r for r in report["results"] if "survival_curve" in r and "push_outcome" not in r]
    agents = list(dict.fromkeys(r["agent"] for r in report["results"]))
    if push:
        names = sorted({r["scenario"] for r in push})
        fig, axes = plt.subplots(1, len(names), figsize=(5.5 * len(names), 3.6))
        for ax, name in zip(np.atleast_1d(axes), names, strict=True):
            for r in (r for r in push if r["scenario"] == name):
                c = r["survival_curve"]
                color = f"C{agents.index(r['agent'])}"
                j50 = format_result(r, "push_impulse_50_Ns")
                ax.plot(
                    [p["impulse_Ns"] for p in c],
                    [100 * p["survival"] for p in c],
                    "o-",
                    color=color,
                    label=f"{short_label(r['agent'])}: J50 {j50} N·s",
                )
                if r.get("push_impulse_50_Ns") is not None:
                    ax.plot(r["push_impulse_50_Ns"], 50, "x", color=color, ms=9, mew=2)
            ax.axhline(50, color="grey", lw=0.8, ls="--")
            ax.set(title=name, xlabel="push impulse (N·s)", ylabel="survival (%)", ylim=(-5, 105))
            ax.grid(alpha=0.3)
            ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), fontsize=8, frameon=False)
        fig.tight_layout()
        written.append(out / "push_survival.png")
        fig.savefig(written[-1], dpi=120, bbox_inches="tight")
        plt.close(fig)
    speed = [r for r in report["results"] if re.fullmatch(r"speed-[\d.]+", r["scenario"])]
    if speed:
        fig, axes = plt.subplots(2, 3, figsize=(14, 7))
        a1, a2, a3, a4, a5 = axes.ravel()[:5]
        axes.ravel()[5].axis("off")
        for agent in dict.fromkeys(r["agent"] for r in speed):
            rows_ = [r for r in speed if r["agent"] == agent]
            v = np.array([float(r["scenario"].split("-")[1]) for r in rows_])
            color = f"C{agents.index(agent)}"
            label = short_label(agent)
            a1.plot(v, [r["speed_mps"] for r in rows_], "o-", color=color, label=label)
            a2.plot(v, [r["vel_rms_mps"] for r in rows_], "o-", color=color, label=label)
            surv = np.array([100 * r["survival_rate"] for r in rows_])
            ci = np.array([[100 * c for c in r["survival_ci"]] for r in rows_])
            err = np.stack([surv - ci[:, 0], ci[:, 1] - surv])
            a3.errorbar(v, surv, yerr=err, fmt="o-", color=color, capsize=3, label=label)
            a4.plot(v, [100 * r["com_rms_m"] for r in rows_], "o-", color=color, label=label)
            a5.plot(v, [r["cost_of_transport"] for r in rows_], "o-", color=color, label=label)
        lim = max(float(r["scenario"].split("-")[1]) for r in speed)
        a1.plot([0, lim], [0, lim], color="grey", lw=0.8, ls="--", label="commanded")
        a1.set(xlabel="commanded speed (m/s)", ylabel="mean CoM speed (m/s)")
        a2.set(xlabel="commanded speed (m/s)", ylabel="stride velocity error RMS (m/s)")
        a3.set(xlabel="commanded speed (m/s)", ylabel="survival (%, 95 % CI)", ylim=(-5, 105))
        a4.set(xlabel="commanded speed (m/s)", ylabel="CoM RMS vs plan (cm)")
        a5.set(xlabel="commanded speed (m/s)", ylabel="cost of transport")
        for ax in axes.ravel()[:5]:
            ax.grid(alpha=0.3)
        fig.tight_layout()
        legend_below(fig, a1, max_columns=4)
        written.append(out / "speed_tracking.png")
        fig.savefig(written[-1], dpi=120, bbox_inches="tight")
        plt.close(fig)
    return written


def main(argv: list[str] | None = None) -> list[Path]:
    """The command line: plots and CSV of a stored report; the files written."""
    import argparse
    import json

    p = argparse.ArgumentParser(description="Plots and CSV of a stored evaluation report.")
    p.add_argument("report", type=Path, help="an evaluate.py --json report")
    p.add_argument("--plot", type=Path, help="write the plots into this directory")
    p.add_argument("--csv", type=Path, help="write the result table here")
    p.add_argument(
        "--pair",
        nargs=3,
        metavar=("AGENT", "OTHER_REPORT", "OTHER_AGENT"),
        help="the push benchmark's paired J50 comparison of AGENT (this report) against "
        "OTHER_AGENT of OTHER_REPORT, a report of the same draws",
    )
    p.add_argument(
        "--pair-scenario",
        metavar="SCENARIO",
        help="the push benchmark --pair compares (push, push-0.5), where the reports have "
        "more than one",
    )
    args = p.parse_args(argv)

    def read(path: Path) -> dict:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            p.error(f"cannot read {path}: {exc}")

    report = read(args.report)
    if args.pair:
        from agents.evaluation.push_report import push_lines

        name, other, other_name = args.pair
        try:
            row = paired_across((report, name), (read(Path(other)), other_name), args.pair_scenario)
        except ValueError as exc:
            p.error(str(exc))
        print(push_lines({"results": [], "push_vs_plan_only": [row]})[0])
    written = write_plots(report, args.plot) if args.plot else []
    if args.csv:
        write_csv(report, args.csv)
        written.append(args.csv)
    for path in written:
        print(f"wrote {path}")
    return written


if __name__ == "__main__":
    main()
