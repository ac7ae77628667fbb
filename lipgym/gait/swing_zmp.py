"""The swinging leg's share of the ZMP, as a known term the CoM plan compensates (eq. 19).

The LIP plan puts the whole-body CoM ``X`` on the bounded solution. Where one leg swings, the
multibody ZMP is not the LIP's ``X − Ẍ/ω²``: the leg's links accelerate below the CoM, and the
rate of their angular momentum about it moves the ZMP. With link ``i`` of mass ``m_i`` at height
``z_i`` and horizontal acceleration ``ẍ_i`` (vertical accelerations neglected, CoM height ``h``),

    x_zmp = X − Ẍ/ω² + Σ_i m_i (h − z_i) ẍ_i / (M g).

For a leg swinging about its hip (height ``z_h``), ``ẍ_i ≈ ẍ_f (z_h − z_i)/(z_h − z_f)`` with
``ẍ_f`` the swing foot's acceleration, so the extra term is ``k ẍ_f`` with one gain (s²),

    k = Σ_i m_i (h − z_i)(z_h − z_i) / ((z_h − z_f) M g)

(:func:`lipgym.robots.swing_zmp_gain` computes it from a model: 0.0037 s² for the G1, 5 cm of
ZMP at the 14 m/s² of a 0.25 m step in 0.45 s). The same holds in ``y``. It is the whole-body-CoM
form of the paper's swing-foot compensation (Sec. IV-C, :mod:`lipgym.lip.compensation`): for the
ZMP to follow ``z^d``, the CoM follows the bounded solution of the LIP driven by
``z^d − k ẍ_f`` (eq. 19, by the linearity of eq. 27). The swing trajectories are quintics, so
``k ẍ_f`` is a piecewise cubic and the compensated plan stays in closed form.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from lipgym.gait.swing import SwingTrajectory
from lipgym.lip import PiecewisePolynomial
from lipgym.lip.polynomial import taylor_shift

__all__ = ["swing_zmp_term"]


#: d²/dτ² of τ^k, k = 2…5, as the factor on c_k
_ACCEL_FACTORS = np.array([[2.0], [6.0], [12.0], [20.0]])


def _accel_rows(c: np.ndarray) -> np.ndarray:
    """(4, 3) acceleration coefficients (local time, lowest degree first) of quintic ``c``."""
    return c[2:6] * _ACCEL_FACTORS


def swing_zmp_term(
    swings: Sequence[SwingTrajectory | None], t: float, gain: float
) -> tuple[PiecewisePolynomial, PiecewisePolynomial]:
    """``(k ẍ_f(t), k ÿ_f(t))`` (m, world) from ``t`` (s) on: the swinging foot's horizontal
    acceleration (m/s²) over every swing that lands after ``t``, times ``gain`` k (s²); zero
    between swings. Swings must not overlap in time (one foot in the air at a time)."""
    pieces: list[tuple[float, float, np.ndarray]] = []
    for sw in swings:
        if sw is None or sw.t_land <= t:
            continue
        if sw.via_xy_yaw is None:
            pieces.append((sw.t_lift, sw.t_land, sw.xy_yaw))
        else:
            pieces.append((sw.t_lift, sw.t_via, sw.xy_yaw))
            pieces.append((sw.t_via, sw.t_land, sw.via_xy_yaw))
    pieces.sort(key=lambda p: p[0])
    breaks: list[float] = [float(t)]
    rows: list[np.ndarray] = [np.zeros((4, 3))]
    for a, b, c in pieces:
        if b <= t:
            continue
        acc = _accel_rows(c)
        if a < t:  # the swing in progress: its polynomial from t on
            acc = taylor_shift(acc.T, np.full(3, t - a)).T
            a = t
        if a > breaks[-1]:  # after a gap (zero since the last break)
            breaks.append(float(a))
            rows.append(acc)
        elif a == breaks[-1]:  # at t, or abutting the previous piece (a via point)
            rows[-1] = acc
        else:
            raise ValueError(f"swings overlap in time: one starts at {a} s before {breaks[-1]} s")
        breaks.append(float(b))
        rows.append(np.zeros((4, 3)))
    coeffs = np.array(rows) * float(gain)  # (n, 4, 3)
    return (
        PiecewisePolynomial(breaks, coeffs[:, :, 0]),
        PiecewisePolynomial(breaks, coeffs[:, :, 1]),
    )
