"""Each checkpoint against plan-only, scenario by scenario, with the targets of the benchmark.

Targets (same scenarios and seeds for both agents: every difference is a paired one):

- the push benchmark (``push``): a J50 larger than plan-only's, decided by the paired bootstrap
  CI of the difference (:func:`agents.evaluation.stats.paired_j50`): "better" or "worse" only
  where the CI excludes 0, else "no measurable difference" (the target is then not met);
- the fixed-phase sweeps (``push-sagittal``, ``push-lateral``): the interpolated J50 at least
  twice plan-only's; where one of the two lies outside the sweep, its bounds
  (``push_impulse_50_bounds_Ns``) decide when they can, else the row is undecided (None);
- flat and speed (``flat``, ``speed-*``): survival and velocity tracking (stride velocity error
  RMS) no worse than plan-only's; each row says whether the difference is measurable (its
  paired bootstrap 95 % CI excludes 0) or within the noise;
- mismatch: survival pooled over the ``mismatch-*`` scenarios at least plan-only's pooled + 20
  percentage points (a per-scenario +20 points is out of reach where plan-only already survives
  85 %); the per-scenario rows are reported beside it, without a target;
- rough: reported, no target.

:func:`push_comparisons` also compares each checkpoint with the plan-only baseline on its own
controller (``plan-only(<preset>)``), where the report has one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.evaluation.metrics import j50_bounds
from agents.evaluation.report import format_result, format_value
from agents.evaluation.stats import (
    BOOTSTRAP_REPLICATES,
    bootstrap_weights,
    paired_j50,
    wilson_interval,
)
from agents.plan_only import PlanOnlyAgent

__all__ = ["markdown_comparison", "markdown_results", "push_comparisons", "vs_plan_only"]

PLAN_ONLY_NAME = PlanOnlyAgent.name
PUSH_RATIO = 2.0
MISMATCH_MARGIN = 0.20
MISMATCH_POOLED = "mismatch (pooled)"


def _push_met(plan: dict[str, Any], agent: dict[str, Any]) -> bool | None:
    """``J50_agent >= PUSH_RATIO * J50_plan`` where the bounds of the two decide it, else None."""
    p, a = j50_bounds(plan), j50_bounds(agent)
    if p is None or a is None:
        return None
    if a[0] >= PUSH_RATIO * p[1]:
        return True
    if a[1] < PUSH_RATIO * p[0]:
        return False
    return None


def _paired_noise(plan: dict[str, Any], agent: dict[str, Any], metric: str) -> str | None:
    """``"measurable"`` or ``"within noise"``: whether the paired bootstrap 95 % CI of the
    difference agent − plan-only of ``metric`` (survival or velocity error RMS) excludes 0; None
    without per-episode data (a report from before they were kept) or unpaired episodes."""
    pa, pp = agent.get("per_episode"), plan.get("per_episode")
    if pa is None or pp is None or pa["index"] != pp["index"]:
        return None
    w = bootstrap_weights(len(pa["index"]), BOOTSTRAP_REPLICATES, seed=0)
    if metric == "survival_rate":
        d = w @ (np.array(pa["survived"], float) - np.array(pp["survived"], float)) / w.sum(1)
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            ra = np.sqrt((w @ np.array(pa["vel_sq"])) / (w @ np.array(pa["n_vel"], float)))
            rp = np.sqrt((w @ np.array(pp["vel_sq"])) / (w @ np.array(pp["n_vel"], float)))
        d = (ra - rp)[np.isfinite(ra - rp)]
    lo, hi = np.percentile(d, [2.5, 97.5])
    return "within noise" if lo <= 0.0 <= hi else "measurable"


def _row(scenario, plan, agent, metric, target, met, noise=None) -> dict[str, Any]:
    return {
        "agent": agent["agent"],
        "scenario": scenario,
        "metric": metric,
        "plan_only": plan.get(metric),
        "value": agent.get(metric),
        "target": target,
        "met": met,
        "noise": noise,
        "plan_only_text": format_result(plan, metric),
        "value_text": format_result(agent, metric),
    }


def _rows_for(scenario: str, plan: dict[str, Any], agent: dict[str, Any]) -> list[dict]:
    if "push_outcome" in agent and "push_outcome" in plan:
        pair = _paired_push(agent, plan)
        row = _row(scenario, plan, agent, "push_impulse_50_Ns", "> plan-only (paired CI)",
                   pair["verdict"] == "better", pair["verdict"])  # fmt: skip
        return [row]
    if scenario.startswith("push-"):
        met = _push_met(plan, agent)
        return [_row(scenario, plan, agent, "push_impulse_50_Ns", f">= {PUSH_RATIO:g}x plan-only",
                     met)]  # fmt: skip
    if scenario == "flat" or scenario.startswith("speed-"):
        met = agent["survival_rate"] >= plan["survival_rate"]
        out = [_row(scenario, plan, agent, "survival_rate", ">= plan-only", met,
                    _paired_noise(plan, agent, "survival_rate"))]  # fmt: skip
        p, a = plan.get("vel_rms_mps"), agent.get("vel_rms_mps")
        met = None if p is None or a is None else a <= p
        out.append(_row(scenario, plan, agent, "vel_rms_mps", "<= plan-only", met,
                        _paired_noise(plan, agent, "vel_rms_mps")))  # fmt: skip
        return out
    if scenario.startswith("mismatch-"):
        noise = _paired_noise(plan, agent, "survival_rate")
        return [_row(scenario, plan, agent, "survival_rate", "— (see pooled)", None, noise)]
    return [_row(scenario, plan, agent, "survival_rate", "—", None)]


def _pooled_mismatch(results: list[dict[str, Any]], agent: str) -> dict[str, Any] | None:
    rows = [r for r in results if r["agent"] == agent and r["scenario"].startswith("mismatch-")]
    if not rows:
        return None
    k = sum(round(r["survival_rate"] * r["episodes"]) for r in rows)
    n = sum(r["episodes"] for r in rows)
    return {
        "agent": agent,
        "scenario": MISMATCH_POOLED,
        "episodes": n,
        "survival_rate": k / n,
        "survival_ci": list(wilson_interval(k, n)),
        "scenarios": [r["scenario"] for r in rows],
    }


def _paired_push(agent: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    return paired_j50(
        (agent["push_levels_Ns"], agent["push_outcome"]),
        (base["push_levels_Ns"], base["push_outcome"]),
    )


def paired_across(a: tuple[dict[str, Any], str], b: tuple[dict[str, Any], str]) -> dict[str, Any]:
    """Agent ``a[1]`` of report ``a[0]`` against agent ``b[1]`` of report ``b[0]`` on the push
    benchmark, paired: two reports of the same draws (the same seed, episodes, push speed and
    so the same starts, directions and env seeds) compare episode by episode as one report's
    agents do. :class:`ValueError` naming what differs, or a missing agent."""
    rows = []
    for report, name in (a, b):
        row = next(
            (r for r in report["results"] if r["agent"] == name and "push_outcome" in r), None
        )
        if row is None:
            have = [r["agent"] for r in report["results"] if "push_outcome" in r]
            raise ValueError(f"no push benchmark result of agent {name!r}; the report has {have}")
        rows.append(row)
    for key in ("seed", "push_episodes", "push_speed_mps"):  # env seeds follow from the seed
        if a[0].get(key) != b[0].get(key):
            raise ValueError(f"the reports' {key} differ: {a[0].get(key)} vs {b[0].get(key)}")
    if not np.allclose(rows[0]["push_angles"], rows[1]["push_angles"]):
        raise ValueError("the reports' push directions differ: not the same draws")
    pair = _paired_push(rows[0], rows[1])
    return {"agent": a[1], "baseline": b[1], "scenario": rows[0]["scenario"], **pair}


def push_comparisons(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Paired J50 comparisons of the push benchmark: each agent against plan-only, and each
    checkpoint against the plan-only baseline on its own controller where the report has one:
    ``{agent, baseline, scenario, difference, difference_ci, ratio, ratio_ci, verdict}``."""
    push = [r for r in report["results"] if "push_outcome" in r]
    by_name = {r["agent"]: r for r in push}
    presets = {a["name"]: a.get("preset") for a in report.get("agents", [])}
    out = []
    for r in push:
        if r["agent"] == PLAN_ONLY_NAME:
            continue
        bases = [PLAN_ONLY_NAME]
        own = f"{PLAN_ONLY_NAME}({presets.get(r['agent'])})"
        if not r["agent"].startswith(PLAN_ONLY_NAME) and own in by_name:
            bases.append(own)
        for b in bases:
            if b in by_name:
                pair = _paired_push(r, by_name[b])
                out.append({"agent": r["agent"], "baseline": b, "scenario": r["scenario"], **pair})
    return out


def vs_plan_only(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows ``{agent, scenario, metric, plan_only, value, target, met, noise}`` for every agent
    but plan-only and scenario of a report (``met`` None: no target or no value; ``noise``:
    "measurable" / "within noise" for the paired walking differences, the verdict for the push
    benchmark), then the pooled mismatch row per agent."""
    plan = {r["scenario"]: r for r in report["results"] if r["agent"] == PLAN_ONLY_NAME}
    rows: list[dict[str, Any]] = []
    for r in report["results"]:
        if r["agent"] != PLAN_ONLY_NAME and r["scenario"] in plan:
            rows.extend(_rows_for(r["scenario"], plan[r["scenario"]], r))
    base = _pooled_mismatch(report["results"], PLAN_ONLY_NAME)
    if base is not None:
        for agent in dict.fromkeys(r["agent"] for r in report["results"]):
            pooled = _pooled_mismatch(report["results"], agent)
            if agent == PLAN_ONLY_NAME or pooled is None:
                continue
            need = base["survival_rate"] + MISMATCH_MARGIN
            met = pooled["survival_rate"] >= need - 1e-12
            rows.append(_row(MISMATCH_POOLED, base, pooled, "survival_rate",
                             f">= plan-only + {MISMATCH_MARGIN:.0%}", met))  # fmt: skip
    return rows


def markdown_comparison(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`vs_plan_only` as a Markdown table."""
    lines = [
        "| agent | scenario | metric | plan-only | agent | target | met | difference |",
        "| --- | --- | --- | ---: | ---: | --- | --- | --- |",
    ]
    for r in rows:
        met = {True: "yes", False: "**no**", None: "—"}[r["met"]]
        lines.append(
            f"| {r['agent']} | {r['scenario']} | {r['metric']} "
            f"| {r.get('plan_only_text', format_value(r['plan_only']))} "
            f"| {r.get('value_text', format_value(r['value']))} | {r['target']} | {met} "
            f"| {r.get('noise') or '—'} |"
        )
    return "\n".join(lines)


def markdown_results(report: dict[str, Any]) -> str:
    """The per-agent, per-scenario results of a report as a Markdown table."""
    cols = (
        ("survival_rate", "survival"),
        ("distance_m", "distance m"),
        ("vel_rms_mps", "vel err RMS m/s"),
        ("com_rms_m", "CoM err RMS m"),
        ("push_impulse_50_Ns", "J50 N·s"),
        ("cost_of_transport", "CoT"),
        ("mean_abs_residual", "mean abs action"),
    )
    lines = [
        "| scenario | agent | episodes | " + " | ".join(h for _, h in cols) + " |",
        "| --- | --- | ---: | " + " | ".join("---:" for _ in cols) + " |",
    ]
    order = list(dict.fromkeys(r["scenario"] for r in report["results"]))
    for scenario in order:
        for r in (r for r in report["results"] if r["scenario"] == scenario):
            cells = " | ".join(format_result(r, k) for k, _ in cols)
            lines.append(f"| {scenario} | {r['agent']} | {r['episodes']} | {cells} |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> str:
    """``python -m agents.evaluation.compare REPORT.json``: both tables of an evaluation
    report, as Markdown."""
    import argparse
    import json

    p = argparse.ArgumentParser(description="Markdown tables of an evaluate.py JSON report")
    p.add_argument("report", help="evaluate.py --json output")
    args = p.parse_args(argv)
    with open(args.report) as fh:
        report = json.load(fh)
    text = markdown_results(report) + "\n\n" + markdown_comparison(vs_plan_only(report))
    print(text)
    return text


if __name__ == "__main__":
    main()
