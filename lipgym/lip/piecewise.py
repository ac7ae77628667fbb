"""Piecewise polynomials on [t0, +inf): the class of ZMP trajectories the closed form accepts.

A :class:`PiecewisePolynomial` has breaks ``t0 < t1 < ... < t_{M-1}``; piece ``j`` covers
``[t_j, t_{j+1})`` and the last piece extends to ``+inf``. Piece ``j`` is

    p_j(t) = sum_k c[j, k] (t - t_j)^k,      k = 0 .. K-1 (lowest degree first),

so a jump between pieces is allowed (a ZMP that steps from one foot to the other) and a final
ramp or higher-degree tail is allowed ("divergence of the same type as the input", footnote 1 of
the seed paper). Sums and scalings build ZMP references by the linearity of eq. (27).
"""

from __future__ import annotations

import bisect
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.lip.polynomial import (
    _as_rows,
    _finite,
    _transfer_shape,
    _transfer_shapes,
    horner,
    taylor_shift,
)

__all__ = ["PiecewisePolynomial", "horner", "taylor_shift"]


class PiecewisePolynomial:
    """A piecewise polynomial of time on ``[breaks[0], +inf)``.

    Args:
        breaks: strictly increasing break times ``t_0 < ... < t_{M-1}`` (s).
        coeffs: one coefficient sequence per piece, in local time ``t - t_j``, lowest degree
            first. Pieces may have different lengths (they are zero-padded); shape (M, K) as an
            array is accepted too.

    Values are evaluated at scalar or array ``t`` (any shape) without a Python loop per sample.
    Evaluating before ``breaks[0]`` raises ``ValueError``.

    Example:
        >>> zmp = PiecewisePolynomial(breaks=[0.0, 0.5], coeffs=[[0.0], [1.0]])
        >>> float(zmp(0.7))
        1.0
    """

    __slots__ = ("_breaks", "_breaks_list", "_coeffs", "_coeffs_list")

    def __init__(self, breaks: ArrayLike, coeffs: ArrayLike | Sequence[Sequence[float]]) -> None:
        b = np.asarray(breaks, dtype=float)
        if b.ndim != 1 or b.size == 0:
            raise ValueError(f"breaks must be a non-empty 1-D sequence, got shape {b.shape}")
        _finite("breaks", b)
        if b.size > 1 and not (b[1:] > b[:-1]).all():
            raise ValueError("breaks must be strictly increasing (t0 < t1 < ... < tM-1)")
        if isinstance(coeffs, np.ndarray) and coeffs.ndim == 2 and coeffs.shape[1] > 0:
            c = np.array(coeffs, dtype=float)  # fast path: one copy, no per-row work
            if c.shape[0] != b.size:
                raise ValueError(
                    f"coeffs must have one row per break: got {c.shape[0]} rows for {b.size} breaks"
                )
        else:
            rows = _as_rows(coeffs)
            if len(rows) != b.size:
                raise ValueError(
                    f"coeffs must have one row per break: got {len(rows)} rows for {b.size} breaks"
                )
            n_k = max(len(r) for r in rows)
            if n_k == 0:
                raise ValueError("coeffs rows must hold at least one coefficient")
            c = np.zeros((b.size, n_k))
            for j, r in enumerate(rows):
                c[j, : len(r)] = r
        _finite("coeffs", c)
        self._breaks = b
        self._coeffs = c
        self._breaks.setflags(write=False)
        self._coeffs.setflags(write=False)
        self._breaks_list = b.tolist()
        self._coeffs_list: list[list[float]] | None = None  # built on the first scalar query

    @classmethod
    def _trusted(cls, breaks: NDArray[np.float64], coeffs: NDArray[np.float64]):
        """Construct from arrays this module built from validated input (no checks)."""
        self = object.__new__(cls)
        self._breaks = np.asarray(breaks, dtype=float)
        self._coeffs = np.asarray(coeffs, dtype=float)
        self._breaks.setflags(write=False)
        self._coeffs.setflags(write=False)
        self._breaks_list = self._breaks.tolist()
        self._coeffs_list = None
        return self

    # ------------------------------------------------------------------ builders
    @classmethod
    def constant(cls, value: float, t0: float = 0.0) -> PiecewisePolynomial:
        """``value`` for all ``t >= t0``."""
        return cls([t0], [[value]])

    @classmethod
    def step(
        cls, t_step: float, before: float = 0.0, after: float = 1.0, t0: float = 0.0
    ) -> PiecewisePolynomial:
        """``before`` on ``[t0, t_step)``, ``after`` from ``t_step`` on (a ZMP jump)."""
        if not t_step > t0:
            raise ValueError(f"t_step must be > t0 = {t0}, got {t_step}")
        return cls([t0, t_step], [[before], [after]])

    @classmethod
    def ramp(
        cls, slope: float, value0: float = 0.0, t_start: float | None = None, t0: float = 0.0
    ) -> PiecewisePolynomial:
        """``value0`` until ``t_start`` (default ``t0``), then ``value0 + slope (t - t_start)``."""
        if t_start is None or t_start == t0:
            return cls([t0], [[value0, slope]])
        if not t_start > t0:
            raise ValueError(f"t_start must be >= t0 = {t0}, got {t_start}")
        return cls([t0, t_start], [[value0], [value0, slope]])

    @classmethod
    def transfer(
        cls,
        t_start: float,
        t_end: float,
        before: float = 0.0,
        after: float = 1.0,
        kind: str = "quintic",
        t0: float | None = None,
    ) -> PiecewisePolynomial:
        """Smooth transfer from ``before`` to ``after`` on ``[t_start, t_end]``, held after.

        ``kind="cubic"``: s(u) = 3u^2 - 2u^3 (zero end slopes); ``kind="quintic"``:
        s(u) = 10u^3 - 15u^4 + 6u^5 (zero end slopes and curvatures), u = (t - t_start)/T.
        ``t0`` (default ``t_start``) is where the function starts; ``before`` holds on
        ``[t0, t_start)``.
        """
        t0 = t_start if t0 is None else t0
        if not t_end > t_start:
            raise ValueError(f"t_end must be > t_start = {t_start}, got {t_end}")
        if t_start < t0:
            raise ValueError(f"t_start must be >= t0 = {t0}, got {t_start}")
        shape = _transfer_shape(kind, t_end - t_start)
        body = [(after - before) * s for s in shape]
        body[0] += before
        breaks, rows = [t_start, t_end], [body, [after]]
        if t_start > t0:
            breaks, rows = [t0, *breaks], [[before], *rows]
        return cls(breaks, rows)

    @classmethod
    def from_levels(
        cls,
        levels: ArrayLike,
        transfer_starts: ArrayLike,
        transfer_duration: ArrayLike,
        t0: float = 0.0,
        kind: str = "quintic",
    ) -> PiecewisePolynomial:
        """Constant levels joined by smooth transfers: a ZMP reference for a footstep sequence.

        ``levels[0]`` holds from ``t0``; transfer ``i`` moves from ``levels[i]`` to
        ``levels[i+1]`` on ``[transfer_starts[i], transfer_starts[i] + transfer_duration[i]]``
        (one duration for all, or one each); the last level holds forever. A scalar
        ``transfer_duration = 0`` gives jumps.
        """
        lv = np.asarray(levels, dtype=float)
        ts = np.asarray(transfer_starts, dtype=float)
        if lv.ndim != 1 or ts.ndim != 1 or lv.size != ts.size + 1:
            raise ValueError(
                "levels must have one more entry than transfer_starts "
                f"(got {lv.size} levels, {ts.size} transfers)"
            )
        _finite("levels", lv)
        _finite("transfer_starts", ts)
        durations = np.asarray(transfer_duration, dtype=float)
        jumps = durations.ndim == 0 and float(durations) == 0.0
        durations = np.broadcast_to(durations, ts.shape)
        if not np.all(np.isfinite(durations)) or (
            not jumps and durations.size and not np.all(durations > 0)
        ):
            raise ValueError("transfer_duration must be finite and > 0 (or a scalar 0 for jumps)")
        ends = ts + durations
        if ts.size and (ts[0] < t0 or np.any(ts[1:] < ends[:-1])):
            raise ValueError("transfer_starts must be >= t0 and transfers must not overlap")
        if jumps:
            breaks = np.concatenate([[t0], ts])
            rows = lv[:, None]
            if ts.size and ts[0] == t0:
                breaks, rows = breaks[1:], rows[1:]
            return cls(breaks, rows)
        n = ts.size
        shape = _transfer_shapes(kind, durations)
        breaks = np.empty(2 * n + 1)
        rows = np.zeros((2 * n + 1, max(shape.shape[1], 1)))
        breaks[0] = t0
        rows[0, 0] = lv[0]
        breaks[1::2] = ts
        breaks[2::2] = ends
        rows[1::2] = (lv[1:] - lv[:-1])[:, None] * shape
        rows[1::2, 0] = lv[:-1]
        rows[2::2, 0] = lv[1:]
        # Drop zero-length holds: between abutting transfers, and before a transfer at t0.
        keep = np.ones(breaks.size, dtype=bool)
        keep[2 : 2 * n : 2] = ends[:-1] < ts[1:]
        if n and ts[0] == t0:
            keep[0] = False
        return cls._trusted(breaks[keep], rows[keep])

    def restrict(self, t_start: float) -> PiecewisePolynomial:
        """The same function on ``[t_start, +inf)`` only (a plan that starts later)."""
        t_start = float(t_start)
        j = self.piece_index(t_start)
        shift = t_start - self._breaks_list[j]
        head = taylor_shift(self._coeffs[j : j + 1], np.array([shift]))
        return PiecewisePolynomial._trusted(
            np.concatenate([[t_start], self._breaks[j + 1 :]]),
            np.concatenate([head, self._coeffs[j + 1 :]]),
        )

    # ------------------------------------------------------------------ accessors
    @property
    def breaks(self) -> NDArray[np.float64]:
        """Break times (s), read-only, shape (M,)."""
        return self._breaks

    @property
    def coeffs(self) -> NDArray[np.float64]:
        """Coefficients per piece in local time, lowest degree first, read-only, shape (M, K)."""
        return self._coeffs

    @property
    def t0(self) -> float:
        """Start time of the domain (s)."""
        return self._breaks_list[0]

    @property
    def degree(self) -> int:
        """Highest power stored (after zero padding)."""
        return self._coeffs.shape[1] - 1

    @property
    def n_pieces(self) -> int:
        return self._breaks.size

    def __repr__(self) -> str:
        return f"PiecewisePolynomial(n_pieces={self.n_pieces}, degree={self.degree}, t0={self.t0})"

    # ------------------------------------------------------------------ evaluation
    def locate(self, t: ArrayLike) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
        """Piece index and local time ``t - t_j`` for each sample (raises before ``t0``)."""
        t = np.asarray(t, dtype=float)
        if t.size and not np.all(t >= self._breaks_list[0]):
            if np.any(np.isnan(t)):
                raise ValueError("t must not be NaN")
            raise ValueError(f"t must be >= t0 = {self.t0} (the first break), got min {t.min()}")
        idx = np.searchsorted(self._breaks, t, side="right") - 1
        return idx, t - self._breaks[idx]

    def piece_index(self, t: float) -> int:
        """Index of the piece holding the scalar time ``t``."""
        t = float(t)
        if not t >= self._breaks_list[0]:
            raise ValueError(f"t must be >= t0 = {self.t0} (the first break), got {t}")
        return bisect.bisect_right(self._breaks_list, t) - 1

    def __call__(self, t: ArrayLike, derivative: int = 0) -> NDArray[np.float64] | float:
        """Value (or ``derivative``-th time derivative) at ``t``; scalar in, float out."""
        if derivative:
            return self.derivative(derivative)(t)
        if isinstance(t, float | int) or np.ndim(t) == 0:
            j = self.piece_index(t)  # type: ignore[arg-type]
            tau = float(t) - self._breaks_list[j]  # type: ignore[arg-type]
            if self._coeffs_list is None:
                self._coeffs_list = self._coeffs.tolist()
            acc = 0.0
            for c in reversed(self._coeffs_list[j]):
                acc = acc * tau + c
            return acc
        t = np.asarray(t, dtype=float)
        idx, tau = self.locate(t.ravel())
        return horner(self._coeffs[idx], tau).reshape(t.shape)

    def derivative(self, order: int = 1) -> PiecewisePolynomial:
        """The piecewise ``order``-th derivative (jumps become nothing: a one-sided derivative)."""
        if order < 0 or int(order) != order:
            raise ValueError(f"order must be a non-negative integer, got {order}")
        c = self._coeffs
        for _ in range(int(order)):
            if c.shape[1] == 1:
                c = np.zeros((c.shape[0], 1))
                break
            c = c[:, 1:] * np.arange(1, c.shape[1])[None, :]
        return PiecewisePolynomial(self._breaks, c)

    def value_at_right_ends(self) -> NDArray[np.float64]:
        """Left limits ``p_{j}(t_{j+1}^-)`` of each piece at the next break, shape (M-1,)."""
        h = np.diff(self._breaks)
        return horner(self._coeffs[:-1], h)

    # ------------------------------------------------------------------ algebra
    def refine(self, breaks: ArrayLike) -> PiecewisePolynomial:
        """The same function with extra breaks (each must lie at or after ``t0``)."""
        new = np.union1d(self._breaks, np.asarray(breaks, dtype=float))
        if new[0] < self.t0:
            raise ValueError(f"breaks must be >= t0 = {self.t0}")
        return self._refined(new)

    def _refined(self, new: NDArray[np.float64]) -> PiecewisePolynomial:
        """:meth:`refine` onto ``new``, sorted unique breaks from ``t0`` that hold every one of
        this function's."""
        if new.size == self._breaks.size:  # no break to add: the same function, as it is
            return self
        idx = np.searchsorted(self._breaks, new, side="right") - 1
        shift = new - self._breaks[idx]
        coeffs = self._coeffs[idx]  # a copy (fancy indexing)
        moved = shift != 0.0  # only the pieces that start at a new break change
        coeffs[moved] = taylor_shift(coeffs[moved], shift[moved])
        return PiecewisePolynomial._trusted(new, coeffs)

    def pad_before(self, t0: float, value: float = 0.0) -> PiecewisePolynomial:
        """Prepend a constant ``value`` on ``[t0, self.t0)`` (to add terms that start later)."""
        if not t0 < self.t0:
            raise ValueError(f"t0 must be < the current t0 = {self.t0}, got {t0}")
        c = np.zeros((self.n_pieces + 1, self._coeffs.shape[1]))
        c[0, 0] = value
        c[1:] = self._coeffs
        return PiecewisePolynomial(np.concatenate([[t0], self._breaks]), c)

    def shifted(self, dt: float) -> PiecewisePolynomial:
        """``q(t) = p(t - dt)``: the same shape ``dt`` seconds later."""
        return PiecewisePolynomial(self._breaks + dt, self._coeffs)

    def _aligned(self, other: PiecewisePolynomial) -> tuple[PiecewisePolynomial, ...]:
        if other.t0 != self.t0:
            raise ValueError(
                f"both terms must start at the same t0 (got {self.t0} and {other.t0}); "
                "use pad_before() on the later one"
            )
        if self._breaks_list == other._breaks_list:
            return self, other
        union = np.array(sorted(set(self._breaks_list).union(other._breaks_list)))
        return self._refined(union), other._refined(union)

    def __add__(self, other: object) -> PiecewisePolynomial:
        if isinstance(other, int | float | np.floating | np.integer):
            c = self._coeffs.copy()
            c[:, 0] += float(other)
            return PiecewisePolynomial(self._breaks, c)
        if not isinstance(other, PiecewisePolynomial):
            return NotImplemented
        a, b = self._aligned(other)
        n_k = max(a._coeffs.shape[1], b._coeffs.shape[1])
        c = np.zeros((a.n_pieces, n_k))
        c[:, : a._coeffs.shape[1]] += a._coeffs
        c[:, : b._coeffs.shape[1]] += b._coeffs
        _finite("coeffs", c)  # a sum of finite terms can overflow
        return PiecewisePolynomial._trusted(a._breaks, c)

    __radd__ = __add__

    def __neg__(self) -> PiecewisePolynomial:
        return PiecewisePolynomial(self._breaks, -self._coeffs)

    def __sub__(self, other: object) -> PiecewisePolynomial:
        if isinstance(other, PiecewisePolynomial):
            # self + (−other) without building −other: x − y is x + (−y), and refining −other
            # gives −(refined other) exactly (zeros aside, which the sum below absorbs alike)
            a, b = self._aligned(other)
            n_k = max(a._coeffs.shape[1], b._coeffs.shape[1])
            c = np.zeros((a.n_pieces, n_k))
            c[:, : a._coeffs.shape[1]] += a._coeffs
            c[:, : b._coeffs.shape[1]] -= b._coeffs
            _finite("coeffs", c)
            return PiecewisePolynomial._trusted(a._breaks, c)
        if isinstance(other, int | float | np.floating | np.integer):
            return self + (-float(other))
        return NotImplemented

    def __rsub__(self, other: object) -> PiecewisePolynomial:
        return (-self) + other

    def __mul__(self, other: object) -> PiecewisePolynomial:
        if isinstance(other, int | float | np.floating | np.integer):
            if not np.isfinite(other):
                raise ValueError("scale factor must be finite")
            c = self._coeffs * float(other)
            _finite("coeffs", c)  # a product of finite numbers can overflow
            return PiecewisePolynomial._trusted(self._breaks, c)
        if not isinstance(other, PiecewisePolynomial):
            return NotImplemented
        a, b = self._aligned(other)
        ka, kb = a._coeffs.shape[1], b._coeffs.shape[1]
        c = np.zeros((a.n_pieces, ka + kb - 1))
        for i in range(ka):
            c[:, i : i + kb] += a._coeffs[:, i : i + 1] * b._coeffs
        return PiecewisePolynomial(a._breaks, c)

    __rmul__ = __mul__

    def __truediv__(self, other: float) -> PiecewisePolynomial:
        return self * (1.0 / float(other))
