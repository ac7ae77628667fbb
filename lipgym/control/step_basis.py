"""The closed-form pieces recovery stepping solves with (:mod:`lipgym.control.recovery`).

- :func:`transfer_value`: the paper's step basis value (Sec. V, eq. 21–23), ``x_u*`` (eq. 16)
  of a held unit step of the ZMP whose smooth transfer starts at a given time;
- :func:`min_norm_box`: the least weighted-norm point on one linear equality inside a box,
  batched (the footstep, ZMP-offset and next-footstep shifts that meet eq. 16 at the measured
  DCM), exact by a sweep over its breakpoints.
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from lipgym.lip import BoundedCoM, PiecewisePolynomial

__all__ = ["min_norm_box", "transfer_value"]


def min_norm_box(
    target: NDArray[np.float64],
    lever: NDArray[np.float64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    weight: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """``argmin Σ w_i v_i²`` subject to ``Σ a_i v_i = b`` and ``lo ≤ v ≤ hi``, batched; where the
    bounds cannot meet ``b``, the ``v`` in the box nearest to meeting it.

    Args:
        target: ``b``, shape ``(...)``.
        lever: ``a > 0``, shape ``(..., n)``.
        lo, hi: bounds, shape ``(..., n)``, ``lo ≤ hi``.
        weight: ``w > 0``, shape ``(n,)`` or ``(..., n)``.

    Returns ``(v (..., n), residual b − a·v (...))``. The problem is separable but for one
    constraint, so its solution is ``v_i(λ) = clip(λ a_i / w_i, lo_i, hi_i)`` for the multiplier
    ``λ`` with ``a·v(λ) = b``. ``a·v(λ)`` is piecewise linear and non-decreasing in ``λ``, with
    breakpoints where a variable meets a bound: it is evaluated there and ``λ`` interpolated on
    the segment that holds ``b`` (exact; ``a·lo`` and ``a·hi`` are its ends).
    """
    b = np.asarray(target, dtype=float)
    a = np.asarray(lever, dtype=float)
    lo = np.asarray(lo, dtype=float)
    hi = np.asarray(hi, dtype=float)
    g = a / np.broadcast_to(np.asarray(weight, dtype=float), a.shape)
    bp = np.sort(np.concatenate([lo / g, hi / g], axis=-1), axis=-1)  # (..., 2n)
    f = (
        a[..., None, :]
        * np.clip(bp[..., :, None] * g[..., None, :], lo[..., None, :], hi[..., None, :])
    ).sum(axis=-1)  # (..., 2n)
    m = bp.shape[-1]
    j = np.clip((f <= b[..., None]).sum(axis=-1) - 1, 0, m - 2)
    take = np.take_along_axis
    f0, f1 = take(f, j[..., None], -1)[..., 0], take(f, j[..., None] + 1, -1)[..., 0]
    l0, l1 = take(bp, j[..., None], -1)[..., 0], take(bp, j[..., None] + 1, -1)[..., 0]
    frac = np.clip(np.divide(b - f0, f1 - f0, out=np.zeros_like(b), where=f1 > f0), 0.0, 1.0)
    lam = l0 + frac * (l1 - l0)
    v = np.clip(lam[..., None] * g, lo, hi)
    return v, b - (a * v).sum(axis=-1)


@lru_cache(maxsize=64)
def _transfer_table(duration: float, omega: float, kind: str) -> tuple[float, NDArray, NDArray]:
    u = PiecewisePolynomial.transfer(0.0, duration, 0.0, 1.0, kind=kind, t0=-1.0)
    grid = np.linspace(0.0, duration, 33)
    values = BoundedCoM(u, omega, xs0=0.0).divergent(grid)
    return float(values[0]), grid, np.asarray(values, dtype=float)


def transfer_value(tau: float, duration: float, omega: float, kind: str = "quintic") -> float:
    """``x_u*`` (eq. 16) of the held unit step whose transfer of ``duration`` (s) started ``tau``
    seconds ago (``tau < 0``: starts in ``−tau`` s): ``σ e^{ω tau}`` before it, 1 after it."""
    sigma, grid, values = _transfer_table(round(float(duration), 9), float(omega), kind)
    if tau <= 0.0:
        return sigma * math.exp(omega * tau)
    if tau >= duration:
        return 1.0
    return float(np.interp(tau, grid, values))
