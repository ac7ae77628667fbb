"""Per (agent, scenario) metrics of evaluation episodes (:func:`aggregate`).

- ``survival_rate``: episodes not terminated (truncation at ``max_episode_steps`` = survived).
- ``distance_m``: mean CoM path length per episode (planar, moving average over one stride,
  :func:`lipgym.walk.path_length`).
- ``speed_mps``: Σ distance / Σ episode time.
- ``vel_rms_mps``: RMS over all steps of ``|info["velocity_avg"] − command[:2]|`` (the
  stride-averaged velocity in the heading frame; the start from standing is included).
- ``com_rms_m`` / ``zmp_rms_m``: RMS of ``|com[:2] − com_ref|`` / ``|zmp − zmp_ref|`` (steps with
  a measured ZMP).
- ``push_impulse_50_Ns``: impulse where survival falls to 50 %, linear between the last sweep
  level with ≥ 50 % and the first with < 50 %; None outside push scenarios or outside the sweep,
  where ``push_impulse_50_bounds_Ns`` (``[lo, hi]``, ``hi`` None for unbounded) says which side:
  ``[J_max, None]`` if survival never falls below 50 % in the sweep, ``[0, J_min]`` if it is
  below from the first level on (``[J50, J50]`` otherwise).
  Both push directions of a sweep pool into it: where one direction survives every level up to
  ``J`` and the other none, the pooled survival is exactly 50 % up to ``J`` and the pooled J50 is
  ``J``; ``push_impulse_50_by_direction_Ns`` (``{direction: J50}``, same rule per direction) shows
  which side holds.
- ``cost_of_transport``: Σ |τ·q̇| dt over the 12 leg joints / (m g · distance), pooled over
  episodes; τ·q̇ is sampled once per env step (50 Hz) from the env's ``data`` (an estimate of the
  500 Hz physics), m the simulated (possibly randomized) total mass.
- ``mean_abs_residual``: mean |action| (clipped to [−1, 1] as the env applies it).
- ``survival_ci``: the Wilson 95 % interval of ``survival_rate``; outside the push sweeps
  ``vel_rms_ci_mps`` and ``com_rms_ci_m`` (bootstrap over episodes) and ``per_episode`` (each
  episode's survival and velocity error sums, in index order: the paired comparisons).
- The push benchmarks (the swept scenarios: ``push``, the envelope's ``push-0.5``):
  :mod:`agents.evaluation.push_metrics`; the keys above about J50 are those of the fixed-phase
  sweeps (``push-sagittal``, ``push-lateral``).
"""

from __future__ import annotations

import math
from typing import Any

from agents.evaluation.push_metrics import push_benchmark_metrics
from agents.evaluation.scenarios import Scenario
from agents.evaluation.stats import bootstrap_rms_ci, wilson_interval

__all__ = ["aggregate", "impulse_at_50", "impulse_at_50_bounds", "j50_bounds"]


def impulse_at_50(curve: list[dict[str, Any]]) -> float | None:
    """Impulse where survival falls to 50 %, linear between the last level with ≥ 50 % and the
    first with < 50 % (levels sorted); None if it never falls below or starts below 50 %."""
    pts = sorted((c["impulse_Ns"], c["survival"]) for c in curve)
    for k, (j, s) in enumerate(pts):
        if s < 0.5:
            if k == 0:
                return None
            j0, s0 = pts[k - 1]
            return float(j0 + (s0 - 0.5) / (s0 - s) * (j - j0))
    return None


def impulse_at_50_bounds(curve: list[dict[str, Any]]) -> tuple[float, float | None] | None:
    """``(lo, hi)`` (N·s) bracketing the impulse at 50 % survival of :func:`impulse_at_50`'s
    curve: ``(J50, J50)`` where it is interpolated, ``(J_max, None)`` (no upper bound) where
    survival never falls below 50 % up to the last level ``J_max``, ``(0, J_min)`` where it is
    below 50 % from the first level ``J_min`` on; None for an empty curve."""
    if not curve:
        return None
    j50 = impulse_at_50(curve)
    if j50 is not None:
        return (j50, j50)
    pts = sorted((c["impulse_Ns"], c["survival"]) for c in curve)
    if pts[0][1] < 0.5:
        return (0.0, float(pts[0][0]))
    return (float(pts[-1][0]), None)


def j50_bounds(result: dict[str, Any]) -> tuple[float, float] | None:
    """``(lo, hi)`` (N·s; ``hi`` may be ``inf``) of a result's J50: ``(J50, J50)`` where it is
    known, else from ``push_impulse_50_bounds_Ns`` (:func:`impulse_at_50_bounds`); None if
    neither is there (not a push scenario, or a report from before the bounds)."""
    j = result.get("push_impulse_50_Ns")
    if j is not None:
        return (j, j)
    b = result.get("push_impulse_50_bounds_Ns")
    if b is None:
        return None
    return (b[0], math.inf if b[1] is None else b[1])


def _rms(sq: float, n: int) -> float | None:
    return math.sqrt(sq / n) if n else None


def aggregate(episodes: list[dict[str, Any]], scenario: Scenario) -> dict[str, Any]:
    """Metrics of one (agent, scenario) from its episodes (records of :func:`run_episode` with
    ``"index"`` and ``"level"`` added), in a fixed order so the sums are reproducible."""
    episodes = sorted(
        episodes, key=lambda e: (e["level"] if e["level"] is not None else -1, e["index"])
    )

    def total(key: str) -> float:
        return float(sum(e[key] for e in episodes))

    dist = total("distance_m")
    work = sum(e["mass_g_N"] * e["distance_m"] for e in episodes)
    out: dict[str, Any] = {
        "episodes": len(episodes),
        "survival_rate": sum(e["survived"] for e in episodes) / len(episodes),
        "distance_m": dist / len(episodes),
        "speed_mps": dist / total("time_s"),
        "vel_rms_mps": _rms(total("vel_sq"), int(total("n_vel"))),
        "com_rms_m": _rms(total("com_sq"), int(total("n_com"))),
        "zmp_rms_m": _rms(total("zmp_sq"), int(total("n_zmp"))),
        "push_impulse_50_Ns": None,
        "cost_of_transport": total("energy_J") / work if work > 0 else None,
        "mean_abs_residual": total("abs_action") / max(1, int(total("n_action"))),
        "mean_episode_steps": total("steps") / len(episodes),
        "terminations": _count(e["termination"] for e in episodes if e["termination"]),
    }
    out["survival_ci"] = list(wilson_interval(sum(e["survived"] for e in episodes), len(episodes)))
    if scenario.swept:
        out.update(push_benchmark_metrics(episodes, scenario))
    elif scenario.levels is not None:
        curve = []
        for li, j in enumerate(scenario.levels):
            eps = [e for e in episodes if e["level"] == li]
            dirs = scenario.directions
            by_dir = {}
            for label, _ in dirs:
                ok = [e["survived"] for e in eps if dirs[e["index"] % len(dirs)][0] == label]
                if ok:
                    by_dir[label] = sum(ok) / len(ok)
            curve.append(
                {
                    "impulse_Ns": j,
                    "episodes": len(eps),
                    "survival": sum(e["survived"] for e in eps) / len(eps),
                    "survival_by_direction": by_dir,
                    "delivered_Ns_mean": sum(e["push_delivered_Ns"] for e in eps) / len(eps),
                }
            )
        out["push_impulse_50_Ns"] = impulse_at_50(curve)
        out["push_impulse_50_bounds_Ns"] = impulse_at_50_bounds(curve)
        out["push_impulse_50_by_direction_Ns"] = {
            label: impulse_at_50(
                [
                    {"impulse_Ns": c["impulse_Ns"], "survival": c["survival_by_direction"][label]}
                    for c in curve
                    if label in c["survival_by_direction"]
                ]
            )
            for label, _ in scenario.directions
        }
        out["survival_curve"] = curve
    else:  # one episode per index: CIs over episodes, and what a paired comparison needs
        out["vel_rms_ci_mps"] = bootstrap_rms_ci(
            [e["vel_sq"] for e in episodes], [e["n_vel"] for e in episodes]
        )
        out["com_rms_ci_m"] = bootstrap_rms_ci(
            [e["com_sq"] for e in episodes], [e["n_com"] for e in episodes]
        )
        out["per_episode"] = {
            "index": [e["index"] for e in episodes],
            "survived": [int(e["survived"]) for e in episodes],
            "vel_sq": [e["vel_sq"] for e in episodes],
            "n_vel": [e["n_vel"] for e in episodes],
        }
    return out


def _count(items) -> dict[str, int]:
    out: dict[str, int] = {}
    for it in items:
        out[it] = out.get(it, 0) + 1
    return dict(sorted(out.items()))
