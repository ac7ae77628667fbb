"""Compensation by linearity (eq. 19, 27) with a swing-foot 3-mass model."""

from __future__ import annotations

import numpy as np
import pytest

from lipgym.lip import (
    BoundedCoM,
    PiecewisePolynomial,
    compensated_plan,
    multibody_zmp,
    omega_from_height,
    swing_foot_compensation,
)

OMEGA = omega_from_height(0.62)


def swing_motion(t_lift=0.2, t_land=0.8, length=0.4, height=0.05):
    """Quintic swing in x, sin²-like quartic bump in z, both polynomial pieces."""
    x = PiecewisePolynomial.transfer(t_lift, t_land, -0.2, -0.2 + length, t0=0.0)
    T = t_land - t_lift
    # z(u) = 16 h u²(1-u)², u = (t - t_lift)/T: zero height and velocity at both ends
    c = 16 * height * np.array([0, 0, 1, -2, 1]) / T ** np.arange(5)
    z = PiecewisePolynomial([0.0, t_lift, t_land], [[0.0], c, [0.0]])
    return x, z


def test_linearity_of_the_bounded_solution():
    zd = PiecewisePolynomial.from_levels([0.0, 0.1], [0.8], 0.2)
    x, z = swing_motion()
    comp = swing_foot_compensation(zd, x, z, swing_mass=3.0, total_mass=33.0)
    total = compensated_plan(zd, comp, OMEGA, xs0=0.1)
    parts = (BoundedCoM(zd, OMEGA, xs0=0.04), BoundedCoM(comp, OMEGA, xs0=0.06))
    t = np.linspace(0, 3, 61)
    np.testing.assert_allclose(
        total.position(t), parts[0].position(t) + parts[1].position(t), atol=1e-12
    )


def test_compensated_body_gives_desired_multibody_zmp():
    zd = PiecewisePolynomial.from_levels([0.0, 0.1], [0.8], 0.2)
    x, z = swing_motion()
    m_f, m = 3.0, 33.0
    comp = swing_foot_compensation(zd, x, z, swing_mass=m_f, total_mass=m)
    t = np.linspace(0, 3, 301)
    naive = BoundedCoM(zd, OMEGA, com0=0.0)
    comped = compensated_plan(zd, comp, OMEGA, com0=0.0)
    err_naive = multibody_zmp(naive, x, z, m_f, m, OMEGA)(t) - zd(t)
    err_comp = multibody_zmp(comped, x, z, m_f, m, OMEGA)(t) - zd(t)
    assert np.max(np.abs(err_comp)) < 1e-10
    assert np.max(np.abs(err_naive)) > 0.01  # the swing foot does move the ZMP


def test_bad_masses():
    zd = PiecewisePolynomial.constant(0.0)
    x, z = swing_motion()
    with pytest.raises(ValueError, match="swing_mass"):
        swing_foot_compensation(zd, x, z, swing_mass=40.0, total_mass=33.0)
    with pytest.raises(ValueError, match="total_mass"):
        swing_foot_compensation(zd, x, z, swing_mass=1.0, total_mass=0.0)
