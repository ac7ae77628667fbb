"""Metrics of a push benchmark (a swept scenario: ``push``, the envelope's ``push-0.5``;
:mod:`agents.evaluation.scenarios`):
survival per impulse level with Wilson intervals, the logistic J50 with bootstrap CIs, pooled
and per direction sector, its Δv, and whether the survivors still walk.

- ``survival_curve``: per level run, ``{impulse_Ns, dv_mps, episodes, survived, survival,
  survival_ci, walking}``; ``walking`` counts the survivors whose CoM speed over the episode's
  last second is at least :data:`WALKING_FRACTION` of the command (a survivor that stopped
  walking is visible).
- ``push_impulse_50_Ns`` and ``push_impulse_50_ci_Ns``: the logistic fit's impulse at 50 %
  survival (never above the last level run: a sweep stopped by its cap gives the bound
  ``push_impulse_50_bounds_Ns`` ``[J_max, None]`` instead) and its 95 % CI (bootstrap over
  episodes, :func:`agents.evaluation.stats.push_j50`);
  ``push_dv_50_mps`` the same as a velocity change (impulse / simulated mass).
- ``push_impulse_50_by_sector_Ns``: per 90° sector (forward, left, backward, right:
  :data:`agents.evaluation.stats.SECTORS`) ``{j50, ci, episodes}``; ``push_worst_sector``,
  ``push_worst_j50_Ns``, ``push_worst_ci_Ns``: the sector of the smallest J50 and that J50 (the
  CI is the bootstrap's of the minimum over sectors).
- ``still_walking_rate`` and its Wilson ``still_walking_ci``: survivors still walking, over
  every level.
- ``survival_fit``: the fitted curve and its 95 % band on a grid of impulses (the plots).
- ``push_outcome``: the (level, episode) survival matrix and ``push_angles``: the episodes'
  directions, what the paired comparison (:func:`agents.evaluation.stats.paired_j50`) needs.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from agents.evaluation.scenarios import G, Scenario
from agents.evaluation.stats import push_j50, survival_band, wilson_interval

__all__ = ["WALKING_FRACTION", "push_benchmark_metrics", "still_walking"]

#: a survivor still walks when its speed over the last second is at least this share of the
#: commanded speed
WALKING_FRACTION = 0.5


def still_walking(episode: dict[str, Any]) -> bool:
    """Whether a survived episode ended walking (:data:`WALKING_FRACTION` of the command)."""
    return bool(episode["survived"]) and (
        episode["last_second_speed_mps"] >= WALKING_FRACTION * episode["command_speed_mps"]
    )


def push_benchmark_metrics(episodes: list[dict[str, Any]], scenario: Scenario) -> dict[str, Any]:
    """The push benchmark's metrics of one agent (the keys of the module docstring) from its
    episodes (``level`` and ``index`` set); the levels are those the agent's sweep ran."""
    n = len(scenario.draws)
    run = sorted({e["level"] for e in episodes})
    outcome = np.zeros((len(run), n))
    mass = float(np.mean([e["mass_g_N"] for e in episodes])) / G
    curve, walking_total, survived_total = [], 0, 0
    for row, li in enumerate(run):
        eps = sorted((e for e in episodes if e["level"] == li), key=lambda e: e["index"])
        if [e["index"] for e in eps] != list(range(n)):
            raise ValueError(f"level {li} of {scenario.name!r} lacks episodes: not paired")
        outcome[row] = [float(e["survived"]) for e in eps]
        k = int(outcome[row].sum())
        walking = sum(still_walking(e) for e in eps)
        walking_total, survived_total = walking_total + walking, survived_total + k
        j = scenario.levels[li]
        curve.append(
            {
                "impulse_Ns": j,
                "dv_mps": j / mass,
                "episodes": n,
                "survived": k,
                "survival": k / n,
                "survival_ci": list(wilson_interval(k, n)),
                "walking": walking,
            }
        )
    levels = [scenario.levels[li] for li in run]
    angles = [d[1] for d in scenario.draws]
    fit = push_j50(levels, outcome, angles)
    j50 = fit["j50"]
    if j50 is not None and j50 > levels[-1]:  # beyond the sweep (capped): a bound, no value
        j50 = None
    grid = np.linspace(0.0, levels[-1] + levels[0], 61)
    band = survival_band(levels, outcome, grid)
    return {
        "survival_curve": curve,
        "push_impulse_50_Ns": j50,
        "push_impulse_50_ci_Ns": fit["ci"],
        "push_impulse_50_bounds_Ns": _bounds(j50, outcome, levels),
        "push_dv_50_mps": None if j50 is None else j50 / mass,
        "push_impulse_50_by_sector_Ns": fit["by_sector"],
        "push_worst_sector": fit.get("worst_sector"),
        "push_worst_j50_Ns": fit.get("worst_j50"),
        "push_worst_ci_Ns": fit.get("worst_ci"),
        "still_walking_rate": walking_total / survived_total if survived_total else None,
        "still_walking_ci": list(wilson_interval(walking_total, survived_total)),
        "simulated_mass_kg": mass,
        "push_levels_Ns": levels,
        "survival_fit": band,
        "push_outcome": outcome.astype(int).tolist(),
        "push_angles": angles,
    }


def _bounds(j50: float | None, outcome: np.ndarray, levels: list[float]) -> list | None:
    """``[J50, J50]``, or where the fit gives no J50 inside the sweep which side it is on:
    ``[J_max, None]`` (survivors at the last level: a sweep stopped by its cap) or
    ``[0, J_min]`` (no survivor at all)."""
    if not levels:
        return None
    if j50 is not None and math.isfinite(j50):
        return [j50, j50]
    if outcome.max() <= 0.0:
        return [0.0, levels[0]]
    return [levels[-1], None]
