"""The "final value" analytical CoM solution of Sec. IV-A, for comparison with the bounded one.

Approaches such as [7], [8], [10] fix the CoM at both ends of a horizon, ``x_c(t0) = x_0`` and
``x_c(T) = x_T``, and take the unique solution of the LIP (1) on ``[t0, T]`` (polynomial particular
solution plus homogeneous terms, C¹ across the pieces). Every solution of (1) from ``x_0`` is the
bounded solution ``x_c^B`` from ``x_0`` (eq. 18) plus a multiple of ``sinh(ω (t − t0))``, which is
zero at ``t0``; so the final-value solution is, in closed form,

    x_c^A(t) = x_c^B(t) + a sinh(ω (t − t0)),    a = (x_T − x_c^B(T)) / sinh(ω (T − t0)).

Continued past ``T`` it grows like ``(a/2) e^{ω (t − t0)}`` unless ``x_T = x_c^B(T)`` (Fig. 5): in
the ``(x_u, x_s)`` coordinates of eq. (11) the extra term is ``a e^{ω(t−t0)}`` on ``x_u`` and
``−a e^{−ω(t−t0)}`` on ``x_s``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.lip.bounded import BoundedCoM
from lipgym.lip.piecewise import PiecewisePolynomial

__all__ = ["FinalValueCoM"]


class FinalValueCoM:
    """CoM trajectory with ``x_c(t0) = com0`` and ``x_c(T) = comT`` fixed (Sec. IV-A).

    Args:
        zmp: the desired ZMP (m), a piecewise polynomial from its ``t0`` on.
        omega: LIP natural frequency (1/s).
        com0: CoM position at ``t0`` (m).
        comT: CoM position required at ``T`` (m).
        T: the final time (s), ``T > t0``.

    Queries accept any ``t ≥ t0``, including ``t > T`` where the solution diverges.
    """

    def __init__(
        self, zmp: PiecewisePolynomial, omega: float, *, com0: float, comT: float, T: float
    ) -> None:
        self._bounded = BoundedCoM(zmp, omega, com0=com0)
        T = float(T)
        comT = float(comT)
        if not math.isfinite(comT):
            raise ValueError(f"comT must be finite, got {comT}")
        if not (math.isfinite(T) and T > zmp.t0):
            raise ValueError(f"T must be finite and > t0 = {zmp.t0}, got {T}")
        self._T = T
        self._comT = comT
        self._a = (comT - float(self._bounded.position(T))) / math.sinh(
            self._bounded.omega * (T - zmp.t0)
        )

    @property
    def bounded(self) -> BoundedCoM:
        """The bounded solution from the same ``com0`` (eq. 18)."""
        return self._bounded

    @property
    def T(self) -> float:
        """Final time (s)."""
        return self._T

    @property
    def divergence_coefficient(self) -> float:
        """``a`` (m): the weight of ``sinh(ω (t − t0))``; zero iff the two solutions coincide."""
        return self._a

    @property
    def bounded_final_value(self) -> float:
        """``x_c^B(T)`` (m): the final value that would keep the solution bounded."""
        return float(self._bounded.position(self._T))

    def _arg(self, t: ArrayLike) -> NDArray[np.float64] | float:
        om = self._bounded.omega
        if np.ndim(t) == 0:
            return om * (float(t) - self._bounded.t0)  # type: ignore[arg-type]
        return om * (np.asarray(t, dtype=float) - self._bounded.t0)

    def position(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``x_c^A(t)`` (m)."""
        return self._bounded.position(t) + self._a * np.sinh(self._arg(t))

    def velocity(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``ẋ_c^A(t)`` (m/s)."""
        return self._bounded.velocity(t) + self._a * self._bounded.omega * np.cosh(self._arg(t))

    def acceleration(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``ẍ_c^A(t) = ω² (x_c^A − x_zmp)`` (m/s²)."""
        return self._bounded.acceleration(t) + self._a * self._bounded.omega**2 * np.sinh(
            self._arg(t)
        )

    def divergent(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``x_u(t) = x_u*(t) + a e^{ω(t − t0)}`` (m)."""
        return self._bounded.divergent(t) + self._a * np.exp(self._arg(t))

    def convergent(self, t: ArrayLike) -> NDArray[np.float64] | float:
        """``x_s(t) = x_s^B(t) − a e^{−ω(t − t0)}`` (m)."""
        return self._bounded.convergent(t) - self._a * np.exp(-self._arg(t))
