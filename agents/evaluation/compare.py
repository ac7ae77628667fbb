"""Each checkpoint against plan-only, scenario by scenario, with the targets of the benchmark.

Targets (same scenarios and seeds for both agents):

- push (``push-sagittal``, ``push-lateral``): the impulse at 50 % survival at least twice
  plan-only's; where one of the two lies outside the sweep, its bounds
  (``push_impulse_50_bounds_Ns``) decide when they can (the agent's J50 above a 20 N·s sweep
  against plan-only's 6.0 is met), else the row is undecided (None);
- flat and speed (``flat``, ``speed-*``): survival and velocity tracking (stride velocity error
  RMS) no worse than plan-only's;
- mismatch (``mismatch-*``): survival at least plan-only's + 20 percentage points;
- rough: reported, no target.
"""

from __future__ import annotations

from typing import Any

from agents.evaluation.metrics import j50_bounds
from agents.evaluation.report import format_result, format_value
from agents.plan_only import PlanOnlyAgent

__all__ = ["markdown_comparison", "markdown_results", "vs_plan_only"]

PLAN_ONLY_NAME = PlanOnlyAgent.name
PUSH_RATIO = 2.0
MISMATCH_MARGIN = 0.20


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


def _rows_for(scenario: str, plan: dict[str, Any], agent: dict[str, Any]) -> list[dict]:
    def row(metric: str, target: str, met: bool | None) -> dict[str, Any]:
        return {
            "agent": agent["agent"],
            "scenario": scenario,
            "metric": metric,
            "plan_only": plan.get(metric),
            "value": agent.get(metric),
            "target": target,
            "met": met,
            "plan_only_text": format_result(plan, metric),
            "value_text": format_result(agent, metric),
        }

    if scenario.startswith("push-"):
        return [row("push_impulse_50_Ns", f">= {PUSH_RATIO:g}x plan-only", _push_met(plan, agent))]
    if scenario == "flat" or scenario.startswith("speed-"):
        out = [
            row(
                "survival_rate",
                ">= plan-only",
                agent["survival_rate"] >= plan["survival_rate"],
            )
        ]
        p, a = plan.get("vel_rms_mps"), agent.get("vel_rms_mps")
        out.append(row("vel_rms_mps", "<= plan-only", None if p is None or a is None else a <= p))
        return out
    if scenario.startswith("mismatch-"):
        met = agent["survival_rate"] >= plan["survival_rate"] + MISMATCH_MARGIN - 1e-12
        return [row("survival_rate", f">= plan-only + {MISMATCH_MARGIN:.0%}", met)]
    return [row("survival_rate", "—", None)]


def vs_plan_only(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows ``{agent, scenario, metric, plan_only, value, target, met}`` for every checkpoint
    and scenario of an :func:`evaluate.evaluate` report (``met`` None: no target or no value)."""
    plan = {r["scenario"]: r for r in report["results"] if r["agent"] == PLAN_ONLY_NAME}
    rows: list[dict[str, Any]] = []
    for r in report["results"]:
        if r["agent"] != PLAN_ONLY_NAME and r["scenario"] in plan:
            rows.extend(_rows_for(r["scenario"], plan[r["scenario"]], r))
    return rows


def markdown_comparison(rows: list[dict[str, Any]]) -> str:
    """The rows of :func:`vs_plan_only` as a Markdown table."""
    lines = [
        "| agent | scenario | metric | plan-only | agent | target | met |",
        "| --- | --- | --- | ---: | ---: | --- | --- |",
    ]
    for r in rows:
        met = {True: "yes", False: "**no**", None: "—"}[r["met"]]
        lines.append(
            f"| {r['agent']} | {r['scenario']} | {r['metric']} "
            f"| {r.get('plan_only_text', format_value(r['plan_only']))} "
            f"| {r.get('value_text', format_value(r['value']))} | {r['target']} | {met} |"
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
