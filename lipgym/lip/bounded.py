"""The bounded CoM trajectory of a piecewise-polynomial ZMP, in closed form (stable inversion).

For a desired ZMP ``z(t)`` the divergent subsystem (12) has exactly one solution that does not
diverge exponentially, eq. (15):

    x_u*(t) = ω ∫_0^∞ e^{−ωτ} z(t + τ) dτ,

and any solution of the convergent subsystem (13) may be paired with it; the CoM is
``x_c = (x_u* + x_s)/2`` by eq. (11). This module evaluates both in closed form — no quadrature
and no ODE solver — for the :class:`~lipgym.lip.piecewise.PiecewisePolynomial` class.

Closed form. For a polynomial ``p`` define the two polynomials

    P[p](τ) = Σ_k p^{(k)}(τ) / ω^k,         Q[p](τ) = Σ_k (−1)^k p^{(k)}(τ) / ω^k.

They satisfy ``P' = ω(P − p)`` and ``Q' = −ω(Q − p)``: P is the bounded solution of (12) and Q a
particular solution of (13) for the input ``p`` alone. On piece ``j`` (local time τ = t − t_j,
length h_j) the exact solutions are therefore

    x_u*(t) = P_j(τ) + D_j e^{−ω (h_j − τ)},      x_s(t) = Q_j(τ) + S_j e^{−ω τ},

where ``D_j`` collects the jumps of ``P`` at the later breaks (a backward recursion, D = 0 on the
last piece, so a final constant or ramp is reproduced exactly) and ``S_j`` carries the initial
condition ``x_s(t0)`` forward through the jumps of ``Q``. Both exponentials are ≤ 1 on their
piece, so the evaluation is numerically stable for any horizon. ``x_u*`` and ``x_s`` are
continuous across ZMP jumps, hence the CoM is C¹ and its acceleration jumps with the ZMP.
"""

from __future__ import annotations

import bisect
import math
from functools import lru_cache
from math import factorial

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.lip.pendulum import check_omega
from lipgym.lip.piecewise import PiecewisePolynomial
from lipgym.lip.polynomial import horner

__all__ = ["BoundedCoM", "bounded_maps"]


@lru_cache(maxsize=64)
def bounded_maps(n_coeffs: int, omega: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Matrices ``Mu, Ms`` (K×K) with ``P = c @ Mu.T`` and ``Q = c @ Ms.T`` on coefficient rows.

    ``Mu[n, n+k] = (n+k)!/n! · ω^{−k}`` and ``Ms[n, n+k] = (−1)^k (n+k)!/n! · ω^{−k}``.
    """
    mu = np.zeros((n_coeffs, n_coeffs))
    ms = np.zeros((n_coeffs, n_coeffs))
    for n in range(n_coeffs):
        for k in range(n_coeffs - n):
            v = factorial(n + k) / factorial(n) * omega ** (-k)
            mu[n, n + k] = v
            ms[n, n + k] = v if k % 2 == 0 else -v
    mu.setflags(write=False)
    ms.setflags(write=False)
    return mu, ms


def _divergent(zmp: PiecewisePolynomial, omega: float):
    """``P_j`` coefficients, piece lengths h (last: inf), ``e^{−ω h_j}``, ``D_j`` and
    ``x_u*(t0)`` of the divergent component's closed form (module docstring, eq. 15–16).
    ``lipgym.lip.capture.boundedness_constraint`` returns the last alone (no trajectory)."""
    mu, _ = bounded_maps(zmp.coeffs.shape[1], omega)
    pu = zmp.coeffs @ mu.T  # P_j coefficients (bounded solution of (12) per piece)
    h = np.append(np.diff(zmp.breaks), np.inf)
    decay = np.exp(-omega * h[:-1]).tolist()
    # Jumps of P at the breaks t_1 .. t_{M-1}: start of piece j minus end of piece j-1.
    jump_u = (pu[1:, 0] - horner(pu[:-1], h[:-1])).tolist()
    m = h.size
    d = [0.0] * m
    for j in range(m - 2, -1, -1):  # backward: D_j = ΔP_{j+1} + e^{−ω h_{j+1}} D_{j+1}
        d[j] = jump_u[j] + (decay[j + 1] * d[j + 1] if j + 1 < m - 1 else 0.0)
    xu0 = float(pu[0, 0]) + (d[0] * decay[0] if m > 1 else 0.0)
    return pu, h, decay, d, xu0


class BoundedCoM:
    """The bounded CoM reference for a ZMP reference, by stable inversion (eq. 11–18).

    Args:
        zmp: the desired ZMP ``x_zmp^d(t)`` (m) as a piecewise polynomial, from its ``t0`` on.
        omega: LIP natural frequency ``ω = sqrt(g/h)`` (1/s), see ``omega_from_height``.
        com0: start the CoM at this position (m): ``x_s(t0) = 2 com0 − x_u*(t0)``, eq. (18).
        xs0: or give the convergent component at ``t0`` directly; ``xs0=0`` is the limit of
            preview control with vanishing control weight and infinite preview (Sec. IV-D).

    Exactly one of ``com0`` / ``xs0`` must be given. The divergent component at ``t0``,
    :attr:`xu0`, is the boundedness constraint (16); the CoM velocity at ``t0`` follows from it,
    ``ẋ_c(t0) = ω (x_u*(t0) − x_s(t0)) / 2`` — with ``com0=`` the plan starts at the actual CoM
    position but not at an arbitrary velocity (Sec. V-B).

    Queries take scalar or array ``t ≥ t0`` (s) and return floats or arrays of ``t``'s shape.
    """

    def __init__(
        self,
        zmp: PiecewisePolynomial,
        omega: float,
        *,
        com0: float | None = None,
        xs0: float | None = None,
    ) -> None:
        if not isinstance(zmp, PiecewisePolynomial):
            raise ValueError(f"zmp must be a PiecewisePolynomial, got {type(zmp).__name__}")
        omega = check_omega(omega)
        if (com0 is None) == (xs0 is None):
            raise ValueError("give exactly one of com0= (eq. 18) or xs0= (the x_s(t0) value)")
        init = float(com0 if com0 is not None else xs0)  # type: ignore[arg-type]
        if not math.isfinite(init):
            raise ValueError(f"{'com0' if com0 is not None else 'xs0'} must be finite, got {init}")
        self._zmp = zmp
        self._omega = omega
        c = zmp.coeffs
        _, ms = bounded_maps(c.shape[1], omega)
        pu, h, decay, d, xu0 = _divergent(zmp, omega)
        ps = c @ ms.T  # Q_j coefficients (particular solution of (13) per piece)
        breaks = zmp.breaks
        # Jumps of Q at the breaks t_1 .. t_{M-1}: start of piece j minus end of piece j-1.
        jump_s = (ps[1:, 0] - horner(ps[:-1], h[:-1])).tolist()
        m = breaks.size
        xs_init = 2.0 * init - xu0 if com0 is not None else init
        s = [0.0] * m
        s[0] = xs_init - float(ps[0, 0])
        for j in range(m - 1):  # forward: S_{j+1} = e^{−ω h_j} S_j − ΔQ_{j+1}
            s[j + 1] = decay[j] * s[j] - jump_s[j]
        self._xu0 = xu0
        self._xs0 = xs_init
        self._h = h
        self._d = np.asarray(d)
        self._s = np.asarray(s)
        self._pu = pu
        self._ps = ps
        self._pos = 0.5 * (pu + ps)
        self._vel = 0.5 * omega * (pu - ps)
        acc = self._pos.copy()
        acc[:, : c.shape[1]] -= c
        self._acc = omega**2 * acc
        # Python-float copies for the scalar fast path, built on the first scalar query.
        self._breaks_list = breaks.tolist()
        self._h_list = h.tolist()
        self._d_list = d
        self._s_list = s
        # per (quantity, piece): its coefficients as floats, reversed for Horner's rule
        self._rows: dict[tuple[str, int], list] = {}
        # Weights of the two exponentials per quantity: value = poly + a·E_u + b·E_s.
        w = 0.5 * omega
        self._exp_weights = {
            "pos": (0.5, 0.5),
            "vel": (w, -w),
            "acc": (0.5 * omega**2, 0.5 * omega**2),
            "xu": (1.0, 0.0),
            "xs": (0.0, 1.0),
            "zmp": (0.0, 0.0),
        }
        self._coef_arrays = {
            "pos": self._pos,
            "vel": self._vel,
            "acc": self._acc,
            "xu": pu,
            "xs": ps,
            "zmp": c,
        }

    # ------------------------------------------------------------------ properties
    @property
    def zmp(self) -> PiecewisePolynomial:
        """The ZMP reference the plan was built for."""
        return self._zmp

    @property
    def omega(self) -> float:
        """LIP natural frequency (1/s)."""
        return self._omega

    @property
    def t0(self) -> float:
        """Start of the plan (s), the ZMP's first break."""
        return self._breaks_list[0]

    @property
    def xu0(self) -> float:
        """``x_u*(t0)``, the boundedness constraint value of eq. (16) (m)."""
        return self._xu0

    @property
    def xs0(self) -> float:
        """``x_s(t0)``, the chosen convergent component at the start (m)."""
        return self._xs0

    @property
    def com0(self) -> float:
        """CoM position at ``t0`` (m)."""
        return 0.5 * (self._xu0 + self._xs0)

    @property
    def vel0(self) -> float:
        """CoM velocity at ``t0`` (m/s)."""
        return 0.5 * self._omega * (self._xu0 - self._xs0)

    # ------------------------------------------------------------------ evaluation
    def _eval(self, key: str, t: ArrayLike) -> NDArray[np.float64] | float:
        wu, ws = self._exp_weights[key]
        om = self._omega
        if isinstance(t, float | int) or np.ndim(t) == 0:
            tf = float(t)  # type: ignore[arg-type]
            if not tf >= self._breaks_list[0]:
                raise ValueError(f"t must be >= t0 = {self.t0}, got {tf}")
            j = bisect.bisect_right(self._breaks_list, tf) - 1
            tau = tf - self._breaks_list[j]
            row = self._rows.get((key, j))
            if row is None:
                row = self._rows[key, j] = self._coef_arrays[key][j].tolist()[::-1]
            acc = 0.0
            for c in row:
                acc = acc * tau + c
            if wu:
                dj = self._d_list[j]
                if dj:
                    acc += wu * dj * math.exp(-om * (self._h_list[j] - tau))
            if ws:
                acc += ws * self._s_list[j] * math.exp(-om * tau)
            return acc
        t = np.asarray(t, dtype=float)
        idx, tau = self._zmp.locate(t.ravel())
        out = horner(self._coef_arrays[key][idx], tau)
        if wu:
            out += wu * self._d[idx] * np.exp(-om * (self._h[idx] - tau))
        if ws:
            out += ws * self._s[idx] * np.exp(-om * tau)
        return out.reshape(t.shape)

    def position(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """CoM position ``x_c(t) = (x_u*(t) + x_s(t)) / 2`` (m), eq. (11)."""
        return self._eval("pos", t)

    def velocity(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """CoM velocity ``ẋ_c(t) = ω (x_u*(t) − x_s(t)) / 2`` (m/s), eq. (11)."""
        return self._eval("vel", t)

    def acceleration(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """CoM acceleration ``ẍ_c = ω² (x_c − x_zmp^d)`` (m/s²), eq. (10)."""
        return self._eval("acc", t)

    def divergent(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``x_u*(t)`` of eq. (15) (m): the bounded divergent component (capture point)."""
        return self._eval("xu", t)

    def convergent(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``x_s(t)``, the solution of eq. (13) from ``x_s(t0)`` (m)."""
        return self._eval("xs", t)

    def zmp_at(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """The ZMP reference ``x_zmp^d(t)`` (m)."""
        return self._eval("zmp", t)

    def state(self, t: float) -> tuple[float, float, float]:
        """``(position, velocity, acceleration)`` at one instant ``t`` (m, m/s, m/s²)."""
        tf = float(t)
        if not tf >= self._breaks_list[0]:
            raise ValueError(f"t must be >= t0 = {self.t0}, got {tf}")
        j = bisect.bisect_right(self._breaks_list, tf) - 1
        tau = tf - self._breaks_list[j]
        om = self._omega
        eu = self._d_list[j] * math.exp(-om * (self._h_list[j] - tau)) if self._d_list[j] else 0.0
        es = self._s_list[j] * math.exp(-om * tau)
        row = self._rows.get(("state", j))
        if row is None:
            rows = (self._pos[j].tolist(), self._vel[j].tolist(), self._acc[j].tolist())
            row = self._rows["state", j] = list(zip(*rows, strict=True))[::-1]
        p = v = a = 0.0
        for cp, cv, ca in row:
            p = p * tau + cp
            v = v * tau + cv
            a = a * tau + ca
        return (
            p + 0.5 * (eu + es),
            v + 0.5 * om * (eu - es),
            a + 0.5 * om * om * (eu + es),
        )

    def __repr__(self) -> str:
        return (
            f"BoundedCoM(omega={self._omega:.4g}, t0={self.t0}, xu0={self._xu0:.6g}, "
            f"xs0={self._xs0:.6g}, pieces={self._zmp.n_pieces})"
        )
