"""Each checkpoint against plan-only, scenario by scenario, with the targets of the benchmark.

Targets (same scenarios and seeds for both agents: every difference is a paired one):

- the push benchmarks (the swept scenarios: ``push``, the envelope's ``push-0.5``; each on its
  own): a J50 larger than plan-only's, decided by the paired bootstrap CI of the difference
  (:func:`agents.evaluation.stats.paired_j50`): "better" or "worse" only where the CI excludes
  0, else "no measurable difference" (the target is then not met);
- the fixed-phase sweeps (``push-sagittal``, ``push-lateral``): the interpolated J50 at least
  twice plan-only's; where one of the two lies outside the sweep, its bounds
  (``push_impulse_50_bounds_Ns``) decide when they can, else the row is undecided (None);
- flat and speed (``flat``, ``speed-*``, and the envelope's ``sideways-*`` and ``turning-*``):
  survival and velocity tracking (stride velocity error RMS) no worse than plan-only's; each row
  says whether the difference is measurable (its paired bootstrap 95 % CI excludes 0) or within
  the noise; where plan-only cannot plan the command (the report's ``not_plannable``) the row
  says so, without a target;
- mismatch: survival pooled over the scenarios of a pool (:func:`pooled_results`: the standard
  ``mismatch-*`` scenarios into :data:`MISMATCH_POOLED`, the envelope's into
  :data:`ENVELOPE_MISMATCH_POOLED`, each on its own) at least plan-only's pooled + 20
  percentage points (a per-scenario +20 points is out of reach where plan-only already survives
  85 %), over the scenarios both ran; the per-scenario rows are reported beside it, without a
  target;
- rough: reported, no target.

:func:`push_comparisons` also compares each checkpoint with the plan-only baseline on its own
controller (``plan-only(<preset>)``), where the report has one.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from agents.evaluation.formatting import format_result, format_value
from agents.evaluation.metrics import j50_bounds
from agents.evaluation.scenarios import ENVELOPE_MISMATCH, ENVELOPE_MISMATCH_POOL, MISMATCH_POOL
from agents.evaluation.stats import (
    BOOTSTRAP_REPLICATES,
    bootstrap_weights,
    paired_j50,
    wilson_interval,
)
from agents.plan_only import PlanOnlyAgent

__all__ = [
    "markdown_comparison",
    "markdown_results",
    "paired_across",
    "pool_of",
    "pooled_results",
    "push_comparisons",
    "vs_plan_only",
]

PLAN_ONLY_NAME = PlanOnlyAgent.name
PUSH_RATIO = 2.0
MISMATCH_MARGIN = 0.20
MISMATCH_POOLED = MISMATCH_POOL
ENVELOPE_MISMATCH_POOLED = ENVELOPE_MISMATCH_POOL
_WALKING = ("speed-", "sideways-", "turning-")  # scenario name prefixes with the flat targets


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


def _not_plannable_row(scenario: str, agent: dict[str, Any], reason: str) -> dict[str, Any]:
    """The row of a scenario the agent ran and plan-only could not plan (no target)."""
    row = _row(scenario, {}, agent, "survival_rate", "— (plan-only: not plannable)", None)
    return {**row, "plan_only_text": "not plannable", "noise": reason}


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
    if scenario == "flat" or scenario.startswith(_WALKING):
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


def pool_of(result: dict[str, Any]) -> str | None:
    """The pooled figure a result counts into: its ``pool`` (the scenario's
    :attr:`~agents.evaluation.scenarios.Scenario.pool`); in a report from before results named
    it, by the scenario's name (the envelope's mismatch scenarios, else ``mismatch-*``)."""
    if "pool" in result:
        return result["pool"]
    name = result["scenario"]
    if name in ENVELOPE_MISMATCH:
        return ENVELOPE_MISMATCH_POOLED
    return MISMATCH_POOLED if name.startswith("mismatch-") else None


def _pooled(
    results: list[dict[str, Any]], agent: str, pool: str, names: set[str] | None = None
) -> dict[str, Any] | None:
    """``agent``'s survival pooled over its results of ``pool`` (those of scenarios ``names``
    only, if given), with its Wilson interval; None without any."""
    rows = [
        r
        for r in results
        if r["agent"] == agent and pool_of(r) == pool and (names is None or r["scenario"] in names)
    ]
    if not rows:
        return None
    k = sum(round(r["survival_rate"] * r["episodes"]) for r in rows)
    n = sum(r["episodes"] for r in rows)
    return {
        "agent": agent,
        "scenario": pool,
        "episodes": n,
        "survival_rate": k / n,
        "survival_ci": list(wilson_interval(k, n)),
        "scenarios": [r["scenario"] for r in rows],
    }


def _pools(results: list[dict[str, Any]]) -> list[str]:
    return list(dict.fromkeys(p for p in map(pool_of, results) if p is not None))


def pooled_results(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Every agent's pooled survival of each pool of the report (the standard mismatch
    scenarios, the envelope's, each on its own): ``{agent, scenario (the pool's name),
    episodes, survival_rate, survival_ci, scenarios}``."""
    results = report["results"]
    agents = list(dict.fromkeys(r["agent"] for r in results))
    return [
        row
        for pool in _pools(results)
        for agent in agents
        if (row := _pooled(results, agent, pool)) is not None
    ]


def _paired_push(agent: dict[str, Any], base: dict[str, Any]) -> dict[str, Any]:
    return paired_j50(
        (agent["push_levels_Ns"], agent["push_outcome"]),
        (base["push_levels_Ns"], base["push_outcome"]),
    )


def _command(report: dict[str, Any], scenario: str) -> float | None:
    """The forward speed (m/s) of the push benchmark ``scenario`` in ``report``: from its
    scenario description, or, in a report without one, ``push_speed_mps``."""
    for d in report.get("scenarios") or []:
        if d.get("name") == scenario and "vx_range" in d.get("overrides", {}):
            return float(d["overrides"]["vx_range"][0])
    return report.get("push_speed_mps")


def paired_across(
    a: tuple[dict[str, Any], str], b: tuple[dict[str, Any], str], scenario: str | None = None
) -> dict[str, Any]:
    """Agent ``a[1]`` of report ``a[0]`` against agent ``b[1]`` of report ``b[0]`` on a push
    benchmark (``scenario``: ``push``, ``push-0.5``; None: the one each report has), paired:
    two reports of the same draws (the same seed, episodes, push speed and so the same starts,
    directions and env seeds) compare episode by episode as one report's agents do.
    :class:`ValueError` naming what differs, or a missing agent or scenario."""
    rows = []
    for report, name in (a, b):
        swept = [r for r in report["results"] if r["agent"] == name and "push_outcome" in r]
        if scenario is not None and (
            report is a[0] or any(r["scenario"] == scenario for r in swept)
        ):
            # the other report may hold the same benchmark under another name (a report of
            # ``--suite push --push-speed 0.5`` names ``push`` what the envelope's is
            # ``push-0.5``): the draws and the speed are checked below
            swept = [r for r in swept if r["scenario"] == scenario]
        if len(swept) != 1:
            have = [(r["agent"], r["scenario"]) for r in report["results"] if "push_outcome" in r]
            what = "no" if not swept else "more than one"
            where = "" if scenario is None else f" on {scenario!r}"
            hint = " (name the scenario)" if swept else ""
            raise ValueError(
                f"{what} push benchmark result of agent {name!r}{where}{hint}; "
                f"the report has {have}"
            )
        rows.append(swept[0])
    for key in ("seed", "push_episodes"):  # the env seeds follow from the seed
        if a[0].get(key) != b[0].get(key):
            raise ValueError(f"the reports' {key} differ: {a[0].get(key)} vs {b[0].get(key)}")
    speeds = [
        _command(report, row["scenario"]) for report, row in zip((a[0], b[0]), rows, strict=True)
    ]
    if speeds[0] != speeds[1]:
        raise ValueError(f"the reports' push speeds differ: {speeds[0]} vs {speeds[1]}")
    if not np.allclose(rows[0]["push_angles"], rows[1]["push_angles"]):
        raise ValueError("the reports' push directions differ: not the same draws")
    pair = _paired_push(rows[0], rows[1])
    return {"agent": a[1], "baseline": b[1], "scenario": rows[0]["scenario"], **pair}


def push_comparisons(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Paired J50 comparisons of each push benchmark (swept scenario) of the report: each agent
    against plan-only, and each checkpoint against the plan-only baseline on its own controller
    where the report has one, scenario by scenario: ``{agent, baseline, scenario, difference,
    difference_ci, ratio, ratio_ci, verdict}``."""
    push = [r for r in report["results"] if "push_outcome" in r]
    by_name = {(r["agent"], r["scenario"]): r for r in push}
    presets = {a["name"]: a.get("preset") for a in report.get("agents", [])}
    out = []
    for r in push:
        if r["agent"] == PLAN_ONLY_NAME:
            continue
        bases = [PLAN_ONLY_NAME]
        own = f"{PLAN_ONLY_NAME}({presets.get(r['agent'])})"
        if not r["agent"].startswith(PLAN_ONLY_NAME) and (own, r["scenario"]) in by_name:
            bases.append(own)
        for b in bases:
            if (b, r["scenario"]) in by_name:
                pair = _paired_push(r, by_name[b, r["scenario"]])
                out.append({"agent": r["agent"], "baseline": b, "scenario": r["scenario"], **pair})
    return out


def vs_plan_only(report: dict[str, Any]) -> list[dict[str, Any]]:
    """Rows ``{agent, scenario, metric, plan_only, value, target, met, noise}`` for every agent
    but plan-only and scenario of a report (``met`` None: no target or no value; ``noise``:
    "measurable" / "within noise" for the paired walking differences, the verdict for the push
    benchmark), then the pooled rows per pool and agent (over the scenarios of the pool both
    ran)."""
    results = report["results"]
    plan = {r["scenario"]: r for r in results if r["agent"] == PLAN_ONLY_NAME}
    plan_unplannable = {
        u["scenario"]: u["reason"]
        for u in report.get("not_plannable") or []
        if u["agent"] == PLAN_ONLY_NAME
    }
    rows: list[dict[str, Any]] = []
    for r in results:
        if r["agent"] == PLAN_ONLY_NAME:
            continue
        if r["scenario"] in plan:
            rows.extend(_rows_for(r["scenario"], plan[r["scenario"]], r))
        elif r["scenario"] in plan_unplannable:
            rows.append(_not_plannable_row(r["scenario"], r, plan_unplannable[r["scenario"]]))
    for pool in _pools(results):
        for agent in dict.fromkeys(r["agent"] for r in results):
            if agent == PLAN_ONLY_NAME:
                continue
            mine = _pooled(results, agent, pool)
            if mine is None:
                continue
            both = set(mine["scenarios"])
            base = _pooled(results, PLAN_ONLY_NAME, pool, both)
            if base is None:
                continue
            pooled = _pooled(results, agent, pool, set(base["scenarios"]))
            need = base["survival_rate"] + MISMATCH_MARGIN
            met = pooled["survival_rate"] >= need - 1e-12
            rows.append(_row(pool, base, pooled, "survival_rate",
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
    pooled = report.get("pooled")
    if pooled is None:  # a report from before it was stored
        pooled = pooled_results(report)
    rows = report["results"] + pooled
    for scenario in [*order, *dict.fromkeys(p["scenario"] for p in pooled)]:
        for r in (r for r in rows if r["scenario"] == scenario):
            cells = " | ".join(format_result(r, k) for k, _ in cols)
            lines.append(f"| {scenario} | {r['agent']} | {r['episodes']} | {cells} |")
    for u in report.get("not_plannable") or []:
        lines.append(f"| {u['scenario']} | {u['agent']} | — | not plannable: {u['reason']} |")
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
