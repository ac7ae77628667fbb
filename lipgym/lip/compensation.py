"""Compensation of a known extra ZMP term by linearity (Sec. IV-C, eq. 19).

With an extra, fully known term ``x_zmp^comp(t)`` the LIP reads

    ẍ_c − ω² x_c = −ω² x_zmp^d − ω² x_zmp^comp,                                   (19)

so the bounded CoM is that of the summed input, and by the linearity of eq. (27) it is the sum
of the bounded CoM of ``x_zmp^d`` and the (zero-initial-state) bounded response to the extra term.

The classic source of such a term is the swing foot (a "3-mass" model, [21]). Take the body of
mass ``m_b`` at constant height ``h`` and the swing foot, mass ``m_f``, at ``(x_f(t), z_f(t))``,
and neglect vertical accelerations in the ZMP. The multibody ZMP is

    x_zmp = [m_b (x_c − ẍ_c/ω²) + m_f (x_f − z_f ẍ_f / g)] / M,     M = m_b + m_f,

so for the multibody ZMP to equal ``x_zmp^d`` the body CoM must follow the bounded solution of
the LIP driven by ``x_zmp^d + x_zmp^comp`` with

    x_zmp^comp = (m_f / m_b) (x_zmp^d − x_f + z_f ẍ_f / g).
"""

from __future__ import annotations

import math

from lipgym.lip.bounded import BoundedCoM
from lipgym.lip.pendulum import GRAVITY
from lipgym.lip.piecewise import PiecewisePolynomial

__all__ = ["compensated_plan", "multibody_zmp", "swing_foot_compensation"]


def _masses(swing_mass: float, total_mass: float) -> tuple[float, float]:
    m_f, m = float(swing_mass), float(total_mass)
    if not (math.isfinite(m) and m > 0):
        raise ValueError(f"total_mass must be finite and > 0 kg, got {m}")
    if not (math.isfinite(m_f) and 0 <= m_f < m):
        raise ValueError(f"swing_mass must be in [0, total_mass) = [0, {m}) kg, got {m_f}")
    return m_f, m - m_f


def swing_foot_compensation(
    zmp: PiecewisePolynomial,
    foot_x: PiecewisePolynomial,
    foot_z: PiecewisePolynomial,
    swing_mass: float,
    total_mass: float,
    g: float = GRAVITY,
) -> PiecewisePolynomial:
    """``x_zmp^comp`` (m) of a swinging foot for eq. (19), 3-mass model, vertical accel. neglected.

    Args:
        zmp: desired multibody ZMP ``x_zmp^d`` (m).
        foot_x: swing foot horizontal position ``x_f(t)`` (m); its second derivative is used.
        foot_z: swing foot height ``z_f(t)`` above the ground (m).
        swing_mass: foot (or leg) mass moving with the swing trajectory (kg).
        total_mass: robot mass ``M`` (kg).
        g: gravity (m/s²).
    """
    m_f, m_b = _masses(swing_mass, total_mass)
    return (m_f / m_b) * (zmp - foot_x + foot_z * foot_x.derivative(2) / float(g))


def compensated_plan(
    zmp: PiecewisePolynomial,
    compensation: PiecewisePolynomial,
    omega: float,
    *,
    com0: float | None = None,
    xs0: float | None = None,
) -> BoundedCoM:
    """Bounded CoM for the compensated input ``zmp + compensation`` (eq. 19)."""
    return BoundedCoM(zmp + compensation, omega, com0=com0, xs0=xs0)


def multibody_zmp(
    body_x: PiecewisePolynomial | BoundedCoM,
    foot_x: PiecewisePolynomial,
    foot_z: PiecewisePolynomial,
    swing_mass: float,
    total_mass: float,
    omega: float,
    g: float = GRAVITY,
):
    """The 3-mass ZMP (m) as a function of time for a body plan and a swing-foot motion.

    Returns a callable ``t -> x_zmp(t)`` (scalar or array ``t``), for checking a compensation.
    """
    m_f, m_b = _masses(swing_mass, total_mass)
    ax = foot_x.derivative(2)
    M = m_f + m_b

    def zmp_of_t(t):
        if isinstance(body_x, BoundedCoM):
            xb, ab = body_x.position(t), body_x.acceleration(t)
        else:
            xb, ab = body_x(t), body_x(t, derivative=2)
        return (m_b * (xb - ab / omega**2) + m_f * (foot_x(t) - foot_z(t) * ax(t) / g)) / M

    return zmp_of_t
