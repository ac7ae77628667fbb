"""The evaluation's statistics: Wilson intervals, the logistic J50 and its bootstrap CIs,
paired comparisons (agents.evaluation.stats)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from agents.evaluation.stats import (
    SECTORS,
    bootstrap_rms_ci,
    fit_j50,
    paired_j50,
    push_j50,
    sector_of,
    wilson_interval,
)

LEVELS = np.arange(2.0, 24.0, 2.0)


def _sweep(n: int, j50: float, scale: float, seed: int) -> np.ndarray:
    """(levels, n) survival of episodes whose survival probability is logistic in J."""
    rng = np.random.default_rng(seed)
    p = 1.0 / (1.0 + np.exp((LEVELS[:, None] - j50) / scale))
    return (rng.random((len(LEVELS), n)) < p).astype(float)


def _angles(n: int, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-math.pi, math.pi, n)


def test_the_fit_recovers_known_j50s_within_its_ci():
    """Synthetic sweeps with J50 = 6, 10 and 15 N·s: the 95 % CI holds the truth in at least
    17 of 20 sweeps each (the nominal 19), and the estimates centre on it."""
    for true in (6.0, 10.0, 15.0):
        hits, estimates = 0, []
        for seed in range(20):
            res = push_j50(LEVELS, _sweep(24, true, 1.5, seed), _angles(24), replicates=400)
            lo, hi = res["ci"]
            hits += lo <= true <= hi
            estimates.append(res["j50"])
        assert hits >= 17, (true, hits)
        assert abs(np.mean(estimates) - true) < 0.5, (true, np.mean(estimates))


def test_the_ci_narrows_with_more_episodes():
    widths = {}
    for n in (24, 96):
        w = [np.diff(push_j50(LEVELS, _sweep(n, 10.0, 1.5, s), _angles(n), replicates=400)["ci"])
             for s in range(5)]  # fmt: skip
        widths[n] = float(np.mean(w))
    assert widths[96] < 0.7 * widths[24]  # ~ 1/sqrt(4) = 0.5 expected


def test_complete_separation_gives_the_crossing_between_the_levels():
    y = (LEVELS[:, None] < 9.0) * np.ones((1, 24))  # all survive up to 8, all fall from 10
    (j50,) = fit_j50(LEVELS, y.sum(1)[None], np.full((1, len(LEVELS)), 24.0))
    assert 8.0 < j50 < 10.0
    assert fit_j50(LEVELS, np.full(len(LEVELS), 24.0), np.full(len(LEVELS), 24.0)) == math.inf
    assert fit_j50(LEVELS, np.zeros(len(LEVELS)), np.full(len(LEVELS), 24.0)) == -math.inf


def test_the_worst_sector_is_the_weak_direction():
    """Pushes to the left fall at 4 N·s, the rest at 14: pooled in between, worst = left."""
    n = 48
    angles = _angles(n, 1)
    left = np.array([sector_of(a) == "left" for a in angles])
    y = np.where(left[None, :], _sweep(n, 4.0, 0.8, 2), _sweep(n, 14.0, 0.8, 3))
    res = push_j50(LEVELS, y, angles, replicates=300)
    assert res["worst_sector"] == "left"
    assert abs(res["by_sector"]["left"]["j50"] - 4.0) < 1.5
    assert res["by_sector"]["forward"]["j50"] > 11.0
    assert res["worst_ci"][1] < res["by_sector"]["forward"]["ci"][0]
    assert sum(s["episodes"] for s in res["by_sector"].values()) == n


def test_paired_comparison_says_better_only_outside_the_noise():
    a = _sweep(24, 14.0, 1.5, 0)
    b = _sweep(24, 8.0, 1.5, 1)
    assert paired_j50((LEVELS, a), (LEVELS, b))["verdict"] == "better"
    assert paired_j50((LEVELS, b), (LEVELS, a))["verdict"] == "worse"
    same = paired_j50((LEVELS, a), (LEVELS, a))
    assert same["verdict"] == "no measurable difference" and same["difference"] == 0.0
    close = paired_j50((LEVELS, _sweep(24, 10.0, 1.5, 4)), (LEVELS, _sweep(24, 10.3, 1.5, 5)))
    assert close["verdict"] == "no measurable difference"
    with pytest.raises(ValueError, match="same episode draws"):
        paired_j50((LEVELS, a), (LEVELS, a[:, :10]))


@given(st.integers(0, 50), st.integers(1, 50))
def test_wilson_interval_holds_the_rate(k, n):
    k = min(k, n)
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0
    assert (k == 0) == (lo == 0.0) and (k == n) == (hi == 1.0)


def test_sectors_cover_the_circle():
    assert [sector_of(SECTORS[s]) for s in SECTORS] == list(SECTORS)
    assert sector_of(math.radians(44.0)) == "forward" and sector_of(math.radians(46)) == "left"
    assert sector_of(-math.pi) == sector_of(math.pi) == "backward"


def test_rms_ci_brackets_the_pooled_rms():
    rng = np.random.default_rng(0)
    sq, n = rng.uniform(0.1, 0.2, 30), np.full(30, 100)
    lo, hi = bootstrap_rms_ci(sq, n)
    assert lo < math.sqrt(sq.sum() / n.sum()) < hi
    assert bootstrap_rms_ci([0.0], [0]) is None


def test_a_j50_beyond_a_capped_sweep_is_a_bound():
    """A sweep stopped by its cap while most still survive: no J50 above the last level."""
    from agents.evaluation.push_metrics import push_benchmark_metrics
    from agents.evaluation.scenarios import Scenario

    levels = (2.0, 4.0, 6.0)
    sc = Scenario("push", levels=levels, draws=tuple((0.25, a) for a in _angles(8)))
    eps = [
        {"level": li, "index": i, "survived": li < 2 or i % 4 != 0, "mass_g_N": 327.0,
         "last_second_speed_mps": 0.25, "command_speed_mps": 0.25}
        for li in range(3)
        for i in range(8)
    ]  # fmt: skip
    out = push_benchmark_metrics(eps, sc)
    assert out["push_impulse_50_Ns"] is None
    assert out["push_impulse_50_bounds_Ns"] == [6.0, None]
    assert out["still_walking_rate"] == 1.0
    assert [c["survived"] for c in out["survival_curve"]] == [8, 8, 6]
