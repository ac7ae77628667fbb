"""The boundedness constraint (16) and its capture-point form (20).

A CoM state ``(x_c, ẋ_c)`` at ``t0`` lies on the bounded trajectory of a ZMP reference iff its
divergent component equals the boundedness value,

    x_c(t0) + ẋ_c(t0) / ω = x_u*(t0; x_zmp^d) = ω ∫_0^∞ e^{−ωτ} x_zmp^d(t0 + τ) dτ,   (16), (20)

which extends the capture point to any ZMP trajectory: for a constant ZMP the right-hand side is
that ZMP and the constraint says "the capture point is at the ZMP".
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.lip.bounded import BoundedCoM, _divergent
from lipgym.lip.pendulum import check_omega, divergent_component
from lipgym.lip.piecewise import PiecewisePolynomial

__all__ = ["boundedness_constraint", "boundedness_residual"]


def boundedness_constraint(
    zmp: PiecewisePolynomial, omega: float, t: ArrayLike | None = None
) -> NDArray[np.float64] | float:
    """``x_u*(t; zmp)`` (m) of eq. (15); at ``t = zmp.t0`` (default) the value of eq. (16)."""
    if t is not None:
        return BoundedCoM(zmp, omega, xs0=0.0).divergent(t)
    # the number alone, without building the trajectory: BoundedCoM's xu0, bit for bit
    if not isinstance(zmp, PiecewisePolynomial):
        raise ValueError(f"zmp must be a PiecewisePolynomial, got {type(zmp).__name__}")
    return _divergent(zmp, check_omega(omega))[4]


def boundedness_residual(
    position: ArrayLike, velocity: ArrayLike, zmp: PiecewisePolynomial, omega: float
) -> NDArray[np.float64]:
    """``x_c + ẋ_c/ω − x_u*(t0)`` (m), eq. (20): zero iff the state is on the bounded solution.

    Its sign says which way the CoM would run away from the plan if the ZMP stayed as planned.
    """
    return divergent_component(position, velocity, omega) - boundedness_constraint(zmp, omega)
