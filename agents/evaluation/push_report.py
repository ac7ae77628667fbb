"""The push benchmarks' output: their table rows and two figures each.

Every swept scenario (``push``, the envelope's ``push-0.5``: results with a ``push_outcome``)
gets its own lines and figures, named by the scenario (``push`` keeps the names below;
``push-0.5`` writes ``push-0.5_benchmark.png`` and ``push-0.5_directions.png``):

- ``push_benchmark.png``: survival against impulse per agent, the measured levels with their
  Wilson intervals, the logistic fit and its 95 % bootstrap band; Δv on the top axis.
- ``push_directions.png``: J50 per direction sector per agent (polar; the whiskers are the
  bootstrap CIs), the direction a push comes *towards* (forward = the walking direction).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.stats import SECTORS

__all__ = ["format_ci", "plot_push_benchmark", "push_lines"]


def format_ci(ci: list | None, digits: int = 3) -> str:
    """``[lo, hi]`` as text; an unbounded side (None) as ``−∞`` / ``∞``."""
    if ci is None:
        return "[—]"
    lo = "−∞" if ci[0] is None else f"{ci[0]:.{digits}g}"
    hi = "∞" if ci[1] is None else f"{ci[1]:.{digits}g}"
    return f"[{lo}, {hi}]"


def _j50_text(r: dict[str, Any], key: str = "push_impulse_50_Ns", ci_key: str | None = None) -> str:
    v = r.get(key)
    if v is None:
        b = r.get("push_impulse_50_bounds_Ns")
        return "—" if b is None else (f"> {b[0]:g}" if b[1] is None else f"< {b[1]:g}")
    return f"{v:.3g} {format_ci(r.get(ci_key or key.replace('_Ns', '_ci_Ns')))}"


def push_lines(report: dict[str, Any]) -> list[str]:
    """One line per agent and push benchmark (J50 with its CI, Δv, worst sector, still
    walking), then the paired comparisons with plan-only."""
    out = []
    for r in report["results"]:
        if "push_outcome" not in r:
            continue
        walk = r.get("still_walking_rate")
        lo, hi = r["still_walking_ci"]
        walk_text = "—" if walk is None else f"{100 * walk:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"
        dv = r.get("push_dv_50_mps")
        out.append(
            f"{r['agent']} {r['scenario']}: J50 {_j50_text(r)} N·s"
            + ("" if dv is None else f" (Δv {dv:.2f} m/s)")
            + f"; worst direction {r.get('push_worst_sector')} "
            + _j50_text(r, "push_worst_j50_Ns", "push_worst_ci_Ns")
            + f" N·s; survivors still walking {walk_text}"
        )
    for row in report.get("push_vs_plan_only") or []:
        out.append(
            f"{row['agent']} vs {row['baseline']} ({row['scenario']}): J50 difference "
            f"{row['difference']:+.3g} N·s {format_ci(row['difference_ci'])}, ratio "
            f"{row['ratio']:.3g} {format_ci(row['ratio_ci'])}: {row['verdict']}"
            if row["difference"] is not None
            else f"{row['agent']} vs {row['baseline']} ({row['scenario']}): {row['verdict']}"
        )
    return out


def plot_push_benchmark(report: dict[str, Any], out: str | Path, label) -> list[Path]:
    """The two figures of the module docstring for each push benchmark (swept scenario) of
    ``report`` (agents named by ``label(name)``); [] without any."""
    rows = [r for r in report["results"] if "push_outcome" in r]
    written: list[Path] = []
    for scenario in dict.fromkeys(r["scenario"] for r in rows):
        mine = [r for r in rows if r["scenario"] == scenario]
        written += _plot_one(report, mine, Path(out), label, scenario)
    return written


def _plot_one(report: dict[str, Any], rows: list, out: Path, label, scenario: str) -> list[Path]:
    """The two figures of the push benchmark ``scenario`` (its results ``rows``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    stem = re.sub(r"[^A-Za-z0-9._+-]+", "_", scenario)
    agents = list(dict.fromkeys(r["agent"] for r in report["results"]))
    title = "push benchmark" if scenario == "push" else f"push benchmark {scenario}"
    written = []
    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    for r in rows:
        color = f"C{agents.index(r['agent'])}"
        c = r["survival_curve"]
        j = np.array([p["impulse_Ns"] for p in c])
        s = np.array([100 * p["survival"] for p in c])
        ci = np.array([[100 * p["survival_ci"][0], 100 * p["survival_ci"][1]] for p in c])
        ax.errorbar(j, s, yerr=[s - ci[:, 0], ci[:, 1] - s], fmt="o", color=color, ms=4,
                    capsize=2, lw=0.8)  # fmt: skip
        fit = r["survival_fit"]
        g = np.array(fit["impulse_Ns"])
        ax.plot(g, 100 * np.array(fit["fit"]), color=color,
                label=f"{label(r['agent'])}: J50 {_j50_text(r)} N·s")  # fmt: skip
        ax.fill_between(g, 100 * np.array(fit["lo"]), 100 * np.array(fit["hi"]), color=color,
                        alpha=0.15, lw=0)  # fmt: skip
    ax.axhline(50, color="grey", lw=0.8, ls="--")
    ax.set(
        xlabel="push impulse (N·s)",
        ylabel="survival (%)",
        ylim=(-5, 105),
        title=f"{title}: random phase and direction, "
        f"{rows[0]['survival_curve'][0]['episodes']} paired episodes per level",
    )
    ax.title.set_fontsize(10)
    mass = rows[0].get("simulated_mass_kg")
    if mass:
        top = ax.secondary_xaxis("top", functions=(lambda x: x / mass, lambda v: v * mass))
        top.set_xlabel("Δv = impulse / mass (m/s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, frameon=False)
    fig.tight_layout()
    written.append(out / f"{stem}_benchmark.png")
    fig.savefig(written[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)

    fig = plt.figure(figsize=(5.2, 5.6))
    ax = fig.add_subplot(projection="polar")
    names = list(SECTORS)
    theta = np.mod([SECTORS[n] for n in names], 2 * np.pi)  # polar ticks want [0, 2π)
    finite = [
        v
        for r in rows
        for e in r["push_impulse_50_by_sector_Ns"].values()
        for v in (e.get("j50"), *(e.get("ci") or ()))
        if v is not None and math.isfinite(v) and v > 0
    ]
    rmax = 1.15 * max(finite, default=10.0)
    for k, r in enumerate(rows):
        color = f"C{agents.index(r['agent'])}"
        by = r["push_impulse_50_by_sector_Ns"]
        vals = np.array([(by.get(n) or {}).get("j50") or np.nan for n in names], dtype=float)
        ring = np.append(theta, theta[0])
        ax.plot(ring, np.clip(np.append(vals, vals[0]), 0, rmax), "o-", color=color,
                label=label(r["agent"]))  # fmt: skip
        off = (k - (len(rows) - 1) / 2) * 0.06  # side by side, not on top of each other
        for t, n in zip(theta, names, strict=True):  # the CI as a radial whisker
            lo, hi = (by.get(n) or {}).get("ci") or (None, None)
            lo = 0.0 if lo is None else max(0.0, lo)
            hi = rmax if hi is None else min(rmax, hi)
            ax.plot([t + off, t + off], [lo, hi], color=color, lw=1.2, alpha=0.6)
    ax.set_ylim(0, rmax)
    ax.set_xticks(theta, [f"{n}\n" if n in ("forward", "backward") else n for n in names])
    ax.set_theta_zero_location("N")  # forward up, left to the left
    where = "" if scenario == "push" else f", {scenario}"
    ax.set_title(f"J50 by push direction (N·s{where}; whiskers: 95 % CI)", fontsize=10, pad=18)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), fontsize=8, frameon=False)
    fig.tight_layout()
    written.append(out / f"{stem}_directions.png")
    fig.savefig(written[-1], dpi=120, bbox_inches="tight")
    plt.close(fig)
    return written
