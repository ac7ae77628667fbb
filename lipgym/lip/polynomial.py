"""Coefficient kernels of :mod:`lipgym.lip.piecewise`: many rows at once, no loop per row.

A row ``c`` holds ``p(tau) = sum_k c[k] tau^k`` in a piece's local time ``tau = t - t_j``, lowest
degree first (the layout of :attr:`PiecewisePolynomial.coeffs`). Here: evaluation of many rows
at once (Horner), re-expansion about a shifted origin (Taylor shift, used to restrict and refine
a piecewise polynomial), the checks that turn user coefficients into rows, and the unit
smooth-step shapes the ZMP transfers are made of.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from math import comb

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["horner", "taylor_shift"]


def _finite(name: str, value: NDArray[np.float64]) -> None:
    # a finite sum is the cheap test; only a non-finite sum needs the element-wise one
    if not math.isfinite(float(value.sum())) and not np.isfinite(value).all():
        raise ValueError(f"{name} must be finite (no NaN or inf)")


def horner(coeffs: NDArray[np.float64], tau: NDArray[np.float64]) -> NDArray[np.float64]:
    """Evaluate rows of ``coeffs`` (lowest degree first, shape (n, K)) at ``tau`` (shape (n,))."""
    out = np.array(coeffs[:, -1], dtype=float)
    for k in range(coeffs.shape[1] - 2, -1, -1):
        out *= tau
        out += coeffs[:, k]
    return out


def taylor_shift(coeffs: NDArray[np.float64], shift: NDArray[np.float64]) -> NDArray[np.float64]:
    """Re-express polynomials in a shifted local time.

    Given rows ``c`` of ``p(tau) = sum_k c_k tau^k`` and shifts ``d`` (one per row), return rows
    ``c'`` with ``p(tau' + d) = sum_m c'_m tau'^m``, i.e. ``c'_m = sum_{k>=m} C(k, m) d^(k-m) c_k``.
    """
    coeffs = np.atleast_2d(np.asarray(coeffs, dtype=float))
    shift = np.broadcast_to(np.asarray(shift, dtype=float), (coeffs.shape[0],))
    n_k = coeffs.shape[1]
    binom, exponents = _shift_tables(n_k)
    powers = shift[:, None] ** np.arange(n_k)[None, :]
    # terms[:, k, m] = C(k, m) d^(k−m) c_k (zero for m > k), all at once; added to c'_m for
    # k = 0, 1, … in that order, from +0.0
    terms = binom * powers[:, exponents] * coeffs[:, :, None]
    out = terms[:, 0] + 0.0
    for k in range(1, n_k):
        out += terms[:, k]
    return out


@functools.lru_cache(maxsize=16)
def _binomials(n: int) -> NDArray[np.float64]:
    """``C(k, m)`` for ``0 <= m <= k < n`` (zero above the diagonal), read-only, shape (n, n)."""
    b = np.array([[comb(k, m) for m in range(n)] for k in range(n)], dtype=float)
    b.setflags(write=False)
    return b


@functools.lru_cache(maxsize=16)
def _shift_tables(n: int) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """:func:`taylor_shift`'s tables for ``n`` coefficients: ``C(k, m)`` (1, n, n) and the power
    of the shift each term takes, ``k − m`` (0 where ``C(k, m)`` is zero), (n, n); read-only."""
    k, m = np.meshgrid(np.arange(n), np.arange(n), indexing="ij")
    binom = _binomials(n)[None]
    exponents = np.maximum(k - m, 0)
    exponents.setflags(write=False)
    return binom, exponents


def _as_rows(coeffs: ArrayLike | Sequence[Sequence[float]]) -> list[list[float]]:
    if isinstance(coeffs, np.ndarray):
        if coeffs.ndim != 2:
            raise ValueError(f"coeffs as an array must be 2-D (pieces, K), got {coeffs.shape}")
        return coeffs.astype(float).tolist()
    try:
        rows = [np.atleast_1d(np.asarray(r, dtype=float)) for r in coeffs]  # type: ignore[union-attr]
    except (TypeError, ValueError) as exc:
        raise ValueError(f"coeffs must be a sequence of coefficient sequences: {exc}") from exc
    for j, r in enumerate(rows):
        if r.ndim != 1:
            raise ValueError(f"coeffs row {j} must be 1-D, got shape {r.shape}")
    return [r.tolist() for r in rows]


def _transfer_shapes(kind: str, durations: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rows of :func:`_transfer_shape` for many durations, shape (n, K)."""
    T = np.asarray(durations, dtype=float)[:, None]
    if kind == "cubic":
        k = np.arange(4)
        base = np.array([0.0, 0.0, 3.0, -2.0])
    elif kind == "quintic":
        k = np.arange(6)
        base = np.array([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
    elif kind == "linear":
        k = np.arange(2)
        base = np.array([0.0, 1.0])
    else:
        raise ValueError(f"kind must be 'linear', 'cubic' or 'quintic', got {kind!r}")
    return base[None, :] / T ** k[None, :]


def _transfer_shape(kind: str, duration: float) -> list[float]:
    """Coefficients in local time of the unit smooth step s((t - t_s)/T) on [0, T]."""
    T = float(duration)
    if kind == "cubic":
        return [0.0, 0.0, 3.0 / T**2, -2.0 / T**3]
    if kind == "quintic":
        return [0.0, 0.0, 0.0, 10.0 / T**3, -15.0 / T**4, 6.0 / T**5]
    if kind == "linear":
        return [0.0, 1.0 / T]
    raise ValueError(f"kind must be 'linear', 'cubic' or 'quintic', got {kind!r}")
