"""BoundedCoM: closed form vs quadrature and ODE integration; the paper's numbers."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from conftest import five_point_derivative, piecewise_polynomials
from hypothesis import given
from hypothesis import strategies as st
from scipy.integrate import quad, solve_ivp

from lipgym.lip import (
    BoundedCoM,
    PiecewisePolynomial,
    boundedness_constraint,
    boundedness_residual,
    capture_point,
    omega_from_height,
)

OMEGA = omega_from_height(0.8)


def divergent_by_quadrature(zmp: PiecewisePolynomial, omega: float, t: float) -> float:
    """Eq. (15) by adaptive quadrature, piece by piece, tail to +inf."""
    edges = [t, *[b for b in zmp.breaks if b > t]]
    total = 0.0
    for a, b in itertools.pairwise(edges):
        f = lambda s: omega * math.exp(-omega * (s - t)) * zmp(s)  # noqa: E731
        total += quad(f, a, b, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
    f = lambda s: omega * math.exp(-omega * (s - t)) * zmp(s)  # noqa: E731
    total += quad(f, edges[-1], np.inf, epsabs=1e-14, epsrel=1e-13, limit=200)[0]
    return total


@given(piecewise_polynomials(), st.floats(0.0, 4.0), st.floats(2.0, 8.0), st.floats(-1, 1))
def test_divergent_matches_quadrature(zmp, dt, omega, com0):
    plan = BoundedCoM(zmp, omega, com0=com0)
    t = zmp.t0 + dt
    assert abs(plan.divergent(t) - divergent_by_quadrature(zmp, omega, t)) <= 1e-9


@given(piecewise_polynomials(), st.floats(2.0, 8.0), st.floats(-1, 1))
def test_ode_residual_and_derivatives(zmp, omega, com0):
    plan = BoundedCoM(zmp, omega, com0=com0)
    # sample points away from the breaks (derivatives are one-sided there)
    t = np.append(zmp.breaks[:-1] + np.diff(zmp.breaks) / 2, zmp.breaks[-1] + 0.7)
    t = t[np.diff(np.append(zmp.breaks, np.inf)) > 0.02]
    vel_fd = five_point_derivative(plan.position, t)
    acc_fd = five_point_derivative(plan.velocity, t)
    np.testing.assert_allclose(plan.velocity(t), vel_fd, atol=1e-8)
    np.testing.assert_allclose(plan.acceleration(t), acc_fd, atol=1e-7)
    residual = acc_fd - omega**2 * (plan.position(t) - zmp(t))
    assert np.max(np.abs(residual)) <= 1e-7
    # the exact (analytic) identities
    res_exact = plan.acceleration(t) - omega**2 * (plan.position(t) - zmp(t))
    assert np.max(np.abs(res_exact)) <= 1e-8


@given(piecewise_polynomials(), st.floats(2.0, 8.0), st.floats(-1, 1))
def test_com_is_c1_at_every_break(zmp, omega, xs0):
    plan = BoundedCoM(zmp, omega, xs0=xs0)
    for b in zmp.breaks[1:]:
        left = np.nextafter(b, -np.inf)
        assert abs(plan.position(left) - plan.position(b)) <= 1e-9
        assert abs(plan.velocity(left) - plan.velocity(b)) <= 1e-8
        assert abs(plan.divergent(left) - plan.divergent(b)) <= 1e-9


@given(piecewise_polynomials(), st.lists(st.floats(0, 5), min_size=1, max_size=12))
def test_vectorised_equals_scalar(zmp, offsets):
    plan = BoundedCoM(zmp, OMEGA, com0=0.3)
    t = zmp.t0 + np.asarray(offsets)
    for name in ("position", "velocity", "acceleration", "divergent", "convergent"):
        f = getattr(plan, name)
        np.testing.assert_allclose(f(t), [f(float(x)) for x in t], rtol=1e-13, atol=1e-13)
    for x in t:
        np.testing.assert_allclose(
            plan.state(float(x)),
            (plan.position(x), plan.velocity(x), plan.acceleration(x)),
            rtol=1e-13,
            atol=1e-13,
        )


@given(piecewise_polynomials(), st.floats(-1, 1))
def test_forward_integration_follows_closed_form(zmp, com0):
    plan = BoundedCoM(zmp, OMEGA, com0=com0)
    t0 = zmp.t0
    stops = [b for b in zmp.breaks[1:] if b < t0 + 3.0] + [t0 + 3.0]
    y = np.array([plan.position(t0), plan.velocity(t0)])
    a = t0
    worst = 0.0
    for b in stops:  # integrate piece by piece so the solver never steps across a ZMP jump
        sol = solve_ivp(
            lambda t, s: [s[1], OMEGA**2 * (s[0] - zmp(t))],
            (a, b),
            y,
            rtol=1e-12,
            atol=1e-13,
            method="DOP853",
            dense_output=True,
        )
        ts = np.linspace(a, b, 20)
        worst = max(worst, np.max(np.abs(sol.sol(ts)[0] - plan.position(ts))))
        y, a = sol.y[:, -1], b
    assert worst <= 1e-6


def test_bounded_for_100_s():
    rng = np.random.default_rng(0)
    n = 125
    levels = rng.uniform(-1, 1, n + 1)
    zmp = PiecewisePolynomial.from_levels(levels, 0.6 + 0.8 * np.arange(n), 0.2)
    plan = BoundedCoM(zmp, OMEGA, com0=0.0)
    t = np.linspace(0, 100, 20001)
    x = plan.position(t)
    # x_u* is a weighted average of future ZMP values; x_s of past ones and x_s(t0)
    assert np.all(np.abs(x) <= np.max(np.abs(levels)) + 1e-12)
    assert np.all(np.abs(plan.divergent(t)) <= np.max(np.abs(levels)) + 1e-12)
    assert abs(plan.position(200.0) - levels[-1]) < 1e-12


def test_fig4_step_value():
    """Fig. 4: ZMP step at 0.5 s, h = 0.8 m: x_u*(0) = e^{-0.5 ω}."""
    zmp = PiecewisePolynomial(breaks=[0.0, 0.5], coeffs=[[0.0], [1.0]])
    omega = omega_from_height(0.8)
    plan = BoundedCoM(zmp, omega, com0=0.0)
    assert plan.xu0 == pytest.approx(math.exp(-0.5 * omega), abs=1e-15)
    assert plan.divergent(0.5) == pytest.approx(1.0)
    assert plan.divergent(0.2) == pytest.approx(math.exp(-0.3 * omega))
    # the family of x_s: different xs0, same x_u*
    other = BoundedCoM(zmp, omega, xs0=0.7)
    t = np.linspace(0, 3, 31)
    np.testing.assert_array_equal(other.divergent(t), plan.divergent(t))
    assert not np.allclose(other.convergent(t), plan.convergent(t))


@given(piecewise_polynomials(), st.floats(0, 5))
def test_capture_point_identity(zmp, dt):
    """Eq. (20): the divergent component is x_c + ẋ_c / ω along the plan."""
    plan = BoundedCoM(zmp, OMEGA, com0=0.1)
    t = zmp.t0 + dt
    assert plan.divergent(t) == pytest.approx(
        float(capture_point(plan.position(t), plan.velocity(t), OMEGA)), abs=1e-12
    )
    # the number alone (the replanner's fast path) is the trajectory's own value, bit for bit
    assert boundedness_constraint(zmp, OMEGA) == plan.xu0
    assert abs(boundedness_residual(plan.com0, plan.vel0, zmp, OMEGA)) <= 1e-12
    assert boundedness_residual(plan.com0, plan.vel0 + 0.1, zmp, OMEGA) == pytest.approx(
        0.1 / OMEGA
    )


def test_final_ramp_is_exact():
    """A final ramp z = a + b t has x_u* = z + b/ω: divergence of the input's type only."""
    zmp = PiecewisePolynomial([0.0, 1.0], [[0.0], [0.2, 0.5]])
    plan = BoundedCoM(zmp, OMEGA, com0=0.0)
    t = np.array([1.0, 5.0, 50.0])
    np.testing.assert_allclose(plan.divergent(t), zmp(t) + 0.5 / OMEGA, rtol=1e-14)
    np.testing.assert_allclose(plan.velocity(np.array([20.0, 50.0])), 0.5, rtol=1e-12)


def test_com0_and_xs0_choices():
    zmp = PiecewisePolynomial.step(0.5, 0.0, 0.2)
    plan = BoundedCoM(zmp, OMEGA, com0=0.05)
    assert plan.position(0.0) == pytest.approx(0.05)
    assert plan.xs0 == pytest.approx(2 * 0.05 - plan.xu0)  # eq. (18)
    p0 = BoundedCoM(zmp, OMEGA, xs0=0.0)
    assert p0.convergent(0.0) == 0.0
    assert p0.position(0.0) == pytest.approx(p0.xu0 / 2)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"omega": 0.0, "com0": 0.0}, "omega"),
        ({"omega": -1.0, "com0": 0.0}, "omega"),
        ({"omega": np.nan, "com0": 0.0}, "omega"),
        ({"omega": 3.0}, "exactly one"),
        ({"omega": 3.0, "com0": 0.0, "xs0": 0.0}, "exactly one"),
        ({"omega": 3.0, "com0": np.inf}, "com0"),
    ],
)
def test_bad_input(kwargs, match):
    zmp = PiecewisePolynomial.constant(0.0)
    with pytest.raises(ValueError, match=match):
        BoundedCoM(zmp, **kwargs)


def test_bad_time_and_height():
    plan = BoundedCoM(PiecewisePolynomial.constant(0.0, t0=1.0), OMEGA, com0=0.0)
    with pytest.raises(ValueError, match="t must be >= t0"):
        plan.position(0.5)
    with pytest.raises(ValueError, match="t must be >= t0"):
        plan.velocity(np.array([1.5, 0.5]))
    with pytest.raises(ValueError, match="height"):
        omega_from_height(0.0)
    with pytest.raises(ValueError, match="height"):
        omega_from_height(-0.8)
    with pytest.raises(ValueError, match="zmp"):
        BoundedCoM([0.0], OMEGA, com0=0.0)
