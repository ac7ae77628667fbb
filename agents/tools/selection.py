"""Apply the checkpoint selection rule to a validation report of ``evaluate.py``.

The rule every run's rule file states (``docs/results/selection/*_rule.txt``, written before the
run's numbers): against ``plan-only`` (the registered controller) a candidate is *eligible* when

- on ``flat`` and ``speed-0.1`` / ``-0.2`` / ``-0.3`` it survives at least as often and its
  velocity error (RMS, m/s) is at most ``1.05 ×`` plan-only's, and
- on each ``mismatch-*`` scenario it survives at least ``min(plan-only + 20 pp, 100 %)``.

The pick is the eligible candidate with the largest ``min(J50 sagittal, J50 lateral)`` ratio to
plan-only; if none is eligible, the one meeting the most clauses. Ties go to the later
candidate, in the report's agent order (the validation scripts list checkpoints by step).

    python -m agents.tools.selection docs/results/selection/timing_validation_seed1.json
"""

from __future__ import annotations

import argparse
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from agents.evaluation.compare import MISMATCH_MARGIN, PLAN_ONLY_NAME
from agents.evaluation.metrics import j50_bounds

__all__ = ["Candidate", "clauses", "main", "push_ratios", "select"]

BASELINE = PLAN_ONLY_NAME
WALK_SCENARIOS = ("flat", "speed-0.1", "speed-0.2", "speed-0.3")
VEL_TOLERANCE = 1.05  # velocity error at most this times plan-only's
PUSH_SCENARIOS = ("push-sagittal", "push-lateral")


@dataclass(frozen=True)
class Candidate:
    """One candidate's standing under the rule.

    Attributes:
        name: the agent's name in the report.
        clauses: ``{clause: met}`` (see the module docstring).
        ratios: J50 ratio to plan-only, sagittal and lateral (0 where either J50 is missing).
    """

    name: str
    clauses: dict[str, bool]
    ratios: tuple[float, float]

    @property
    def eligible(self) -> bool:
        return all(self.clauses.values())

    @property
    def met(self) -> int:
        return sum(self.clauses.values())


def _by_agent(report: dict[str, Any]) -> dict[str, dict[str, dict[str, Any]]]:
    out: dict[str, dict[str, dict[str, Any]]] = {}
    for r in report["results"]:
        out.setdefault(r["agent"], {})[r["scenario"]] = r
    return out


def clauses(cand: dict[str, dict[str, Any]], base: dict[str, dict[str, Any]]) -> dict[str, bool]:
    """The rule's clauses for one candidate's ``{scenario: metrics}`` against the baseline's.

    Raises:
        KeyError: the report lacks a scenario the rule needs (name in the message).
    """
    out: dict[str, bool] = {}
    for sc in WALK_SCENARIOS:
        if sc not in cand or sc not in base:
            raise KeyError(f"the rule needs scenario {sc!r}: run the flat and speed suites")
        out[f"{sc} survival"] = cand[sc]["survival_rate"] >= base[sc]["survival_rate"]
        out[f"{sc} velocity"] = cand[sc]["vel_rms_mps"] <= VEL_TOLERANCE * base[sc]["vel_rms_mps"]
    mismatch = sorted(sc for sc in base if sc.startswith("mismatch"))
    if not mismatch:
        raise KeyError("the rule needs the mismatch suite's scenarios")
    for sc in mismatch:
        need = min(base[sc]["survival_rate"] + MISMATCH_MARGIN, 1.0)  # the target, capped
        out[sc] = cand[sc]["survival_rate"] >= need - 1e-9
    return out


def push_ratios(
    cand: dict[str, dict[str, Any]], base: dict[str, dict[str, Any]]
) -> tuple[float, float]:
    """Lower bounds of the J50 ratios to the baseline, (sagittal, lateral): a J50 above the
    sweep counts as the sweep's last level, one below it as 0; 0 where either is unknown or the
    baseline's has no upper bound."""
    out = []
    for sc in PUSH_SCENARIOS:
        j, j0 = j50_bounds(cand[sc]), j50_bounds(base[sc])
        ok = j is not None and j0 is not None and 0 < j0[1] < math.inf
        out.append(j[0] / j0[1] if ok else 0.0)
    return out[0], out[1]


def select(report: dict[str, Any]) -> tuple[Candidate, list[Candidate]]:
    """``(pick, every candidate)`` of a validation report; baselines (``plan-only*``) are not
    candidates.

    Raises:
        ValueError: the report has no ``plan-only`` or no candidate.
    """
    agents = _by_agent(report)
    if BASELINE not in agents:
        raise ValueError(f"the report has no {BASELINE!r} agent to compare with")
    base = agents[BASELINE]
    cands = [
        Candidate(name, clauses(rs, base), push_ratios(rs, base))
        for name, rs in agents.items()
        if not name.startswith(BASELINE)
    ]
    if not cands:
        raise ValueError("the report has no candidate (only plan-only agents)")
    eligible = [c for c in cands if c.eligible]
    order = {c.name: k for k, c in enumerate(cands)}
    if eligible:
        pick = max(eligible, key=lambda c: (min(c.ratios), order[c.name]))
    else:
        pick = max(cands, key=lambda c: (c.met, order[c.name]))
    return pick, cands


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("report", type=Path, help="evaluate.py --json output of the validation")
    args = p.parse_args(argv)
    pick, cands = select(json.loads(args.report.read_text()))
    for c in cands:
        miss = [k for k, v in c.clauses.items() if not v]
        print(
            f"{c.name}: {c.met}/{len(c.clauses)} clauses, J50 ratio sagittal {c.ratios[0]:.2f} "
            f"lateral {c.ratios[1]:.2f}" + (f"; misses {', '.join(miss)}" if miss else "")
        )
    how = "eligible, largest min J50 ratio" if pick.eligible else "none eligible: most clauses"
    print(f"pick: {pick.name} ({how})")


if __name__ == "__main__":
    main()
