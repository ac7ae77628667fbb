"""Uncertainty of the evaluation's measurements: Wilson intervals, the logistic J50 and its
bootstrap, paired differences.

- :func:`wilson_interval`: the 95 % interval of a survival rate ``k / n``.
- :func:`fit_j50`: the impulse at 50 % survival of a logistic curve
  ``P(survive | J) = σ(β₀ + β₁ (J − J̄))`` fitted by maximum likelihood to survival counts per
  impulse level (a weak ridge penalty keeps it finite when the levels separate survivors from
  falls completely); ``J50 = J̄ − β₀ / β₁``. Vectorised over bootstrap replicates.
- :func:`push_j50` / :func:`paired_j50`: the J50 of a push sweep (pooled and per direction
  sector) with percentile bootstrap CIs over *episodes*: an episode index is one draw of push
  phase, direction and env seed, run at every impulse level, so a replicate resamples indices
  and keeps each index's outcomes at all levels together. Two agents run on the same draws are
  compared with the same replicates (paired).
- :func:`bootstrap_rms_ci`: the CI of a pooled RMS error over episodes.

Every bootstrap draws from ``numpy.random.default_rng(seed)``: a report is reproducible.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "BOOTSTRAP_REPLICATES",
    "SECTORS",
    "bootstrap_rms_ci",
    "bootstrap_weights",
    "fit_j50",
    "fit_logistic",
    "paired_j50",
    "push_j50",
    "sector_of",
    "survival_band",
    "wilson_interval",
]

#: bootstrap replicates of every CI
BOOTSTRAP_REPLICATES = 1000
#: push direction sectors (heading frame): name → centre angle (rad); each spans ±45°
SECTORS = {"forward": 0.0, "left": math.pi / 2, "backward": math.pi, "right": -math.pi / 2}
_RIDGE = (1e-4, 1e-2)  # ridge on (β₀, β₁): finite under complete separation, negligible else
_Z95 = 1.959963984540054


def wilson_interval(k: int, n: int, z: float = _Z95) -> tuple[float, float]:
    """The Wilson score interval (95 % by default) of a rate ``k / n``; (0, 1) for ``n = 0``."""
    if n <= 0:
        return (0.0, 1.0)
    if k <= 0:
        lo_hi = (0.0, None)
    elif k >= n:
        lo_hi = (None, 1.0)
    else:
        lo_hi = (None, None)
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))
    lo = lo_hi[0] if lo_hi[0] is not None else max(0.0, centre - half)
    hi = lo_hi[1] if lo_hi[1] is not None else min(1.0, centre + half)
    return (lo, hi)


def sector_of(angle: float) -> str:
    """The :data:`SECTORS` name of a push direction (rad, heading frame)."""
    a = math.atan2(math.sin(angle), math.cos(angle))
    for name, centre in SECTORS.items():
        d = math.atan2(math.sin(a - centre), math.cos(a - centre))
        if -math.pi / 4 <= d < math.pi / 4:
            return name
    return "backward"  # a = ±π/4 rounding at the seam


def fit_logistic(
    impulses: ArrayLike, survived: ArrayLike, totals: ArrayLike
) -> tuple[float, NDArray[np.float64], NDArray[np.float64]]:
    """``(J̄, β₀, β₁)`` of ``P(survive | J) = σ(β₀ + β₁ (J − J̄))`` fitted by penalized maximum
    likelihood (Newton's method) to ``survived`` of ``totals`` at each impulse.

    Args:
        impulses: (L,) the impulse levels (N·s); ``J̄`` is their mean.
        survived, totals: (..., L) survivor counts and episode counts (weights: a bootstrap
            replicate's counts need not be integers); leading dimensions are replicates.
    """
    x_raw = np.asarray(impulses, dtype=float)
    k = np.asarray(survived, dtype=float)
    n = np.asarray(totals, dtype=float)
    k, n = np.broadcast_arrays(k, n)
    centre = float(np.mean(x_raw))
    x = x_raw - centre
    shape = k.shape[:-1]
    b0 = np.zeros(shape)
    b1 = np.zeros(shape)
    l0, l1 = _RIDGE
    for _ in range(50):
        p = 1.0 / (1.0 + np.exp(-(b0[..., None] + b1[..., None] * x)))
        r = k - n * p
        w = n * p * (1.0 - p)
        g0 = r.sum(-1) - l0 * b0
        g1 = (r * x).sum(-1) - l1 * b1
        h00 = w.sum(-1) + l0
        h01 = (w * x).sum(-1)
        h11 = (w * x * x).sum(-1) + l1
        det = h00 * h11 - h01 * h01
        d0 = (h11 * g0 - h01 * g1) / det
        d1 = (h00 * g1 - h01 * g0) / det
        step = np.maximum(1.0, np.maximum(np.abs(d0) / 5.0, np.abs(d1) / 2.0))  # damped
        b0 = b0 + d0 / step
        b1 = b1 + d1 / step
        if float(np.max(np.abs(d0) + np.abs(d1), initial=0.0)) < 1e-10:
            break
    return centre, b0, b1


def fit_j50(impulses: ArrayLike, survived: ArrayLike, totals: ArrayLike) -> NDArray[np.float64]:
    """J50 (N·s) of :func:`fit_logistic`: ``J̄ − β₀ / β₁`` per replicate; ``inf`` where no
    episode fell, ``-inf`` where none survived (the curve has no crossing to fit), else the
    fitted crossing (it may lie outside the levels when the data say so)."""
    k, n = np.broadcast_arrays(np.asarray(survived, float), np.asarray(totals, float))
    centre, b0, b1 = fit_logistic(impulses, k, n)
    with np.errstate(divide="ignore", invalid="ignore"):
        j50 = np.where(b1 < 0, centre - b0 / b1, np.nan)
    fell = (n - k).sum(-1) > 1e-9
    lived = k.sum(-1) > 1e-9
    j50 = np.where(~fell, np.inf, np.where(~lived, -np.inf, j50))
    # a curve that does not fall with the impulse (b1 >= 0): no crossing from above
    return np.where(np.isnan(j50), np.where(b0 >= 0, np.inf, -np.inf), j50)


def survival_band(
    levels: ArrayLike,
    outcome: ArrayLike,
    grid: ArrayLike,
    seed: int = 0,
    replicates: int = BOOTSTRAP_REPLICATES,
) -> dict[str, list[float]]:
    """The fitted survival curve on ``grid`` (N·s) and its 95 % bootstrap band:
    ``{"impulse_Ns", "fit", "lo", "hi"}`` (survival fractions)."""
    x = np.asarray(levels, dtype=float)
    y = np.asarray(outcome, dtype=float)
    g = np.asarray(grid, dtype=float)
    w = np.vstack([np.ones((1, y.shape[1])), bootstrap_weights(y.shape[1], replicates, seed)])
    k = w @ y.T
    centre, b0, b1 = fit_logistic(x, k, np.broadcast_to(w.sum(-1, keepdims=True), k.shape))
    p = 1.0 / (1.0 + np.exp(-(b0[:, None] + b1[:, None] * (g - centre))))
    lo, hi = np.percentile(p[1:], [2.5, 97.5], axis=0)
    return {"impulse_Ns": g.tolist(), "fit": p[0].tolist(), "lo": lo.tolist(), "hi": hi.tolist()}


def bootstrap_weights(n: int, replicates: int, seed: int) -> NDArray[np.float64]:
    """(replicates, n) multinomial counts: how often each of ``n`` episodes is drawn."""
    rng = np.random.default_rng(seed)
    return rng.multinomial(n, np.full(n, 1.0 / n), size=replicates).astype(float)


def _percentiles(values: NDArray[np.float64]) -> list[float | None]:
    """The 2.5 and 97.5 percentiles; a bound that is not finite (replicates whose curve has no
    crossing inside the data) is None: unbounded on that side."""
    values = values[~np.isnan(values)]
    if values.size == 0:
        return [None, None]
    with np.errstate(invalid="ignore"):  # inf − inf between two unbounded replicates
        lo, hi = np.percentile(values, [2.5, 97.5])
    return [_finite_or_none(lo), _finite_or_none(hi)]


def _finite_or_none(v: float) -> float | None:
    return float(v) if math.isfinite(v) else None


def _fits(
    levels: NDArray[np.float64], outcome: NDArray[np.float64], weights: NDArray[np.float64]
) -> NDArray[np.float64]:
    """J50 per weight row: ``outcome`` (L, N) 0/1, ``weights`` (B, N)."""
    k = weights @ outcome.T  # (B, L) weighted survivors
    n = np.broadcast_to(weights.sum(-1, keepdims=True), k.shape)
    return fit_j50(levels, k, n)


def push_j50(
    levels: ArrayLike,
    outcome: ArrayLike,
    angles: ArrayLike,
    seed: int = 0,
    replicates: int = BOOTSTRAP_REPLICATES,
) -> dict[str, Any]:
    """J50 of a push sweep with 95 % bootstrap CIs, pooled and per direction sector.

    Args:
        levels: (L,) impulses (N·s).
        outcome: (L, N) survival (1/0) of episode ``i`` at level ``l``.
        angles: (N,) push direction of each episode (rad, heading frame).

    Returns:
        ``{"j50", "ci", "by_sector": {name: {"j50", "ci", "episodes"}}, "worst_sector",
        "worst_j50", "worst_ci"}`` (N·s; None where a J50 is not finite: no fall or no
        survivor in the sweep).
    """
    x = np.asarray(levels, dtype=float)
    y = np.asarray(outcome, dtype=float)
    n = y.shape[1]
    w = bootstrap_weights(n, replicates, seed)
    one = np.ones((1, n))
    sectors = np.array([sector_of(float(a)) for a in np.asarray(angles, dtype=float)])
    out: dict[str, Any] = {"j50": None, "ci": None, "by_sector": {}}
    pooled = _fits(x, y, one)[0]
    out["j50"], out["ci"] = _finite_or_none(pooled), _percentiles(_fits(x, y, w))
    boot_by: dict[str, NDArray[np.float64]] = {}
    for name in SECTORS:
        mask = (sectors == name).astype(float)
        if not mask.any():
            continue
        boot_by[name] = _fits(x, y, w * mask)
        est = _fits(x, y, one * mask)[0]
        out["by_sector"][name] = {
            "j50": _finite_or_none(est),
            "ci": _percentiles(boot_by[name]),
            "episodes": int(mask.sum()),
        }
    if out["by_sector"]:
        worst = min(
            out["by_sector"],
            key=lambda s: (
                out["by_sector"][s]["j50"] if out["by_sector"][s]["j50"] is not None else -math.inf
            ),
        )
        out["worst_sector"] = worst
        out["worst_j50"] = out["by_sector"][worst]["j50"]
        out["worst_ci"] = _percentiles(np.min(np.stack(list(boot_by.values())), axis=0))
    return out


def paired_j50(
    a: tuple[ArrayLike, ArrayLike],
    b: tuple[ArrayLike, ArrayLike],
    seed: int = 0,
    replicates: int = BOOTSTRAP_REPLICATES,
) -> dict[str, Any]:
    """Agent A against agent B on the same push draws: ``J50_A − J50_B`` and ``J50_A / J50_B``
    with paired bootstrap 95 % CIs (the same resampled episodes for both), and the verdict.

    Args:
        a, b: ``(levels (L,), outcome (L, N))`` of each agent; the same N episode draws (each
            agent's sweep may reach other levels).

    Returns:
        ``{"difference", "difference_ci", "ratio", "ratio_ci", "verdict"}``; the verdict is
        ``"better"`` or ``"worse"`` where the difference's CI excludes 0, else ``"no measurable
        difference"``.
    """
    (xa, ya), (xb, yb) = ((np.asarray(x, float), np.asarray(y, float)) for x, y in (a, b))
    if ya.shape[1] != yb.shape[1]:
        raise ValueError(
            f"paired J50 needs the same episode draws: {ya.shape[1]} vs {yb.shape[1]} episodes"
        )
    n = ya.shape[1]
    w = np.vstack([np.ones((1, n)), bootstrap_weights(n, replicates, seed)])
    ja, jb = _fits(xa, ya, w), _fits(xb, yb, w)
    with np.errstate(invalid="ignore", divide="ignore"):
        diff, ratio = ja - jb, ja / jb
    finite_diff = diff[1:][~np.isnan(diff[1:])]
    if finite_diff.size == 0:  # neither curve crosses 50 % anywhere
        lo, hi = -np.inf, np.inf
    else:
        with np.errstate(invalid="ignore"):
            lo, hi = np.percentile(finite_diff, [2.5, 97.5])
    verdict = "better" if lo > 0 else "worse" if hi < 0 else "no measurable difference"
    return {
        "difference": _finite_or_none(diff[0]),
        "difference_ci": [_finite_or_none(lo), _finite_or_none(hi)],
        "ratio": _finite_or_none(ratio[0]),
        "ratio_ci": _percentiles(ratio[1:]),
        "verdict": verdict,
    }


def bootstrap_rms_ci(
    sq: ArrayLike, counts: ArrayLike, seed: int = 0, replicates: int = BOOTSTRAP_REPLICATES
) -> list[float] | None:
    """95 % bootstrap CI over episodes of ``sqrt(Σ sq / Σ counts)`` (a pooled RMS error), from
    each episode's sum of squares and sample count; None without samples."""
    s, c = np.asarray(sq, dtype=float), np.asarray(counts, dtype=float)
    if c.sum() <= 0:
        return None
    w = bootstrap_weights(len(s), replicates, seed)
    tot = w @ c
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt((w @ s) / tot)
    return _percentiles(rms[tot > 0])
