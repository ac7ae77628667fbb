"""The Linear Inverted Pendulum and its divergent/convergent coordinates.

The LIP of eq. (1), ``ẍ_c = ω² (x_c − x_zmp)`` with ``ω = sqrt(g / h)``, splits by the change of
coordinates of eq. (11) into an unstable (divergent) and a stable (convergent) first-order part:

    x_u = x_c + ẋ_c / ω,      ẋ_u =  ω x_u − ω x_zmp      (12)
    x_s = x_c − ẋ_c / ω,      ẋ_s = −ω x_s + ω x_zmp      (13)
    x_c = (x_u + x_s) / 2,    ẋ_c = ω (x_u − x_s) / 2

``x_u`` is the divergent component of motion, i.e. the instantaneous capture point (eq. 20).
All functions broadcast over numpy arrays; positions in m, velocities in m/s, ω in 1/s.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GRAVITY",
    "capture_point",
    "com_from_components",
    "convergent_component",
    "divergent_component",
    "omega_from_height",
]

GRAVITY = 9.81
"""Standard gravity used by default (m/s²)."""


def omega_from_height(height: float, g: float = GRAVITY) -> float:
    """Natural frequency ``ω = sqrt(g / h)`` (1/s) of a LIP of CoM height ``height`` (m), eq. 1."""
    height = float(height)
    g = float(g)
    if not math.isfinite(height) or height <= 0.0:
        raise ValueError(f"height must be a finite value > 0 m, got {height}")
    if not math.isfinite(g) or g <= 0.0:
        raise ValueError(f"g must be a finite value > 0 m/s², got {g}")
    return math.sqrt(g / height)


def check_omega(omega: float) -> float:
    """Return ``omega`` as a float, or raise ``ValueError`` unless it is finite and > 0."""
    omega = float(omega)
    if not math.isfinite(omega) or omega <= 0.0:
        raise ValueError(f"omega must be a finite value > 0 1/s, got {omega}")
    return omega


def divergent_component(
    position: ArrayLike, velocity: ArrayLike, omega: float
) -> NDArray[np.float64]:
    """``x_u = x_c + ẋ_c / ω`` (eq. 11): the divergent component, the capture point (eq. 20)."""
    omega = check_omega(omega)
    return np.asarray(position, dtype=float) + np.asarray(velocity, dtype=float) / omega


def convergent_component(
    position: ArrayLike, velocity: ArrayLike, omega: float
) -> NDArray[np.float64]:
    """``x_s = x_c − ẋ_c / ω`` (eq. 11): the convergent component."""
    omega = check_omega(omega)
    return np.asarray(position, dtype=float) - np.asarray(velocity, dtype=float) / omega


def com_from_components(
    divergent: ArrayLike, convergent: ArrayLike, omega: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Inverse of eq. (11): ``(x_c, ẋ_c) = ((x_u + x_s)/2, ω (x_u − x_s)/2)``."""
    omega = check_omega(omega)
    xu = np.asarray(divergent, dtype=float)
    xs = np.asarray(convergent, dtype=float)
    return 0.5 * (xu + xs), 0.5 * omega * (xu - xs)


capture_point = divergent_component
"""The instantaneous capture point of the LIP, identical to the divergent component (eq. 20)."""
