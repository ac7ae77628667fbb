"""FinalValueCoM (Sec. IV-A, Fig. 5): boundary values, and divergence after T."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import five_point_derivative
from scipy.integrate import solve_ivp

from lipgym.lip import BoundedCoM, FinalValueCoM, PiecewisePolynomial, omega_from_height

OMEGA = omega_from_height(0.8)


def test_boundary_values_and_lip():
    zmp = PiecewisePolynomial.from_levels([0.0, 0.1, 0.3], [0.5, 1.2], 0.2)
    fv = FinalValueCoM(zmp, OMEGA, com0=0.02, comT=0.25, T=1.8)
    assert fv.position(0.0) == pytest.approx(0.02, abs=1e-14)
    assert fv.position(1.8) == pytest.approx(0.25, abs=1e-12)
    t = np.array([0.3, 0.9, 1.6, 2.5])
    acc = five_point_derivative(fv.velocity, t)
    np.testing.assert_allclose(acc, OMEGA**2 * (fv.position(t) - zmp(t)), atol=1e-7)
    np.testing.assert_allclose(fv.acceleration(t), acc, atol=1e-7)
    np.testing.assert_allclose(fv.divergent(t), fv.position(t) + fv.velocity(t) / OMEGA, atol=1e-12)
    np.testing.assert_allclose(
        fv.convergent(t), fv.position(t) - fv.velocity(t) / OMEGA, atol=1e-12
    )


def test_independent_shooting_reaches_final_value():
    """Integrate the LIP from the final-value solution's initial state: it hits comT at T."""
    zmp = PiecewisePolynomial.ramp(1.0)
    fv = FinalValueCoM(zmp, OMEGA, com0=0.0, comT=1.98, T=2.0)
    sol = solve_ivp(
        lambda t, s: [s[1], OMEGA**2 * (s[0] - t)],
        (0.0, 2.0),
        [0.0, fv.velocity(0.0)],
        rtol=1e-12,
        atol=1e-13,
    )
    assert sol.y[0, -1] == pytest.approx(1.98, abs=1e-8)


def test_ramp_coincides_with_bounded():
    """z = t with x_c(0) = 0: the bounded CoM is x_c = t, so x_c^B(2) = 2 exactly (not 2.018)."""
    zmp = PiecewisePolynomial.ramp(1.0)
    fv = FinalValueCoM(zmp, OMEGA, com0=0.0, comT=2.0, T=2.0)
    assert fv.bounded_final_value == pytest.approx(2.0, abs=1e-14)
    assert fv.divergence_coefficient == pytest.approx(0.0, abs=1e-14)
    t = np.linspace(0, 6, 13)
    np.testing.assert_allclose(fv.position(t), t, atol=1e-12)


def test_diverges_after_T():
    zmp = PiecewisePolynomial.ramp(1.0)
    fv = FinalValueCoM(zmp, OMEGA, com0=0.0, comT=1.98, T=2.0)
    bounded = BoundedCoM(zmp, OMEGA, com0=0.0)
    gap_T = abs(fv.position(2.0) - bounded.position(2.0))
    gap_late = abs(fv.position(4.0) - bounded.position(4.0))
    assert gap_T == pytest.approx(0.02, abs=1e-12)
    assert gap_late > 500 * gap_T  # e^{ω·2} ≈ 1100
    assert abs(bounded.position(4.0) - 4.0) < 1e-12


def test_bad_input():
    zmp = PiecewisePolynomial.constant(0.0)
    with pytest.raises(ValueError, match="T must be"):
        FinalValueCoM(zmp, OMEGA, com0=0.0, comT=0.0, T=0.0)
    with pytest.raises(ValueError, match="comT"):
        FinalValueCoM(zmp, OMEGA, com0=0.0, comT=np.nan, T=1.0)
