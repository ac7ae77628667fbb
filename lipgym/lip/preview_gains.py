r"""Gains of the ZMP preview servo (Kajita et al. 2003): the cart-table model and the DARE.

Reference: S. Kajita et al., "Biped walking pattern generation by using preview control of
zero-moment point", ICRA 2003; T. Katayama, T. Ohki, T. Inoue, T. Kato, "Design of an optimal
controller for a discrete-time system subject to previewable demand", Int. J. Control 41(3),
1985. The controller that uses these gains is :class:`lipgym.lip.preview.PreviewController`.

Model (cart-table, jerk input)
------------------------------
With sample time ``dt`` and a jerk ``u(k)`` held constant over ``[t_k, t_{k+1})``, the state
``x(k) = [c, ċ, c̈]ᵀ`` (CoM position, velocity, acceleration) evolves exactly as::

    x(k+1) = A x(k) + B u(k),    A = [[1, dt, dt²/2],      B = [dt³/6,
                                      [0,  1, dt   ],           dt²/2,
                                      [0,  0, 1    ]],          dt   ]

    p(k) = C x(k),               C = [1, 0, −h/g]

where ``p`` is the ZMP of the cart-table / linear inverted pendulum, ``h`` the constant CoM height
and ``g`` gravity (``p = c − (h/g) c̈``, i.e. eq. (9) of the seed paper with ``ω² = g/h``).

Controller (Katayama 1985 incremental formulation, as used by Kajita 2003)
--------------------------------------------------------------------------
With the tracking error ``e(k) = p(k) − p_ref(k)`` and the increments ``Δx(k) = x(k) − x(k−1)``,
``Δu(k) = u(k) − u(k−1)``, the augmented error system with state ``x̃ = [e, Δxᵀ]ᵀ`` is::

    x̃(k+1) = Ã x̃(k) + B̃ Δu(k) − Ĩ Δp_ref(k+1),

    Ã = [[1, C A],   B̃ = [C B,   Ĩ = [1,
         [0,   A]],        B  ],      0₃]

and the cost is the *incremental* one of Kajita 2003 (eq. (8) there) with ``Q_x = 0``::

    J = Σ_{i=k}^{∞}  Q_e e(i)² + R Δu(i)²

(the weight ``R`` is on the jerk *increment* ``Δu``, not on ``u``). Let ``P`` be the stabilising
solution of the discrete algebraic Riccati equation (``scipy.linalg.solve_discrete_are``)::

    P = ÃᵀPÃ − ÃᵀPB̃ (R + B̃ᵀPB̃)⁻¹ B̃ᵀPÃ + Q̃,     Q̃ = diag(Q_e, 0, 0, 0),

and ``K = (R + B̃ᵀPB̃)⁻¹ B̃ᵀPÃ = [G_i, G_x]`` (scalar integral gain, 3-vector state gain). With
the closed-loop matrix ``Ã_c = Ã − B̃K``, the preview gains are::

    G_p(j) = −(R + B̃ᵀPB̃)⁻¹ B̃ᵀ (Ã_cᵀ)^{j−1} P Ĩ,      j = 1 … N,   N = round(T_preview / dt)

so that ``G_p(1) = −G_i`` (Kajita's recursion ``X_1 = −Ã_cᵀPĨ``, ``X_j = Ã_cᵀX_{j−1}``,
``G_p(j) = (R + B̃ᵀPB̃)⁻¹B̃ᵀX_{j−1}`` gives the same numbers). Summing ``Δu`` over time gives the
familiar control law (Kajita 2003, eq. (9))::

    u(k) = −G_i Σ_{i=0}^{k} e(i) − G_x x(k) − Σ_{j=1}^{N} G_p(j) p_ref(k+j),

which assumes that the reference stays at ``p_ref(k+N)`` after the preview window.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

__all__ = ["PreviewGains", "compute_gains"]


def _check_positive(name: str, value: float) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite real number > 0, got {value!r}") from None
    if not math.isfinite(v) or v <= 0.0:
        raise ValueError(f"{name} must be a finite real number > 0, got {value!r}")
    return v


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class PreviewGains:
    """Gains of the Kajita/Katayama ZMP preview servo for one axis (see module docstring).

    Attributes:
        dt: sample time, s.
        height: CoM height ``h``, m.
        g: gravitational acceleration, m/s².
        q_e: weight ``Q_e`` on the squared ZMP error, 1/m².
        r: weight ``R`` on the squared jerk increment ``Δu``.
        n_preview: number of preview samples ``N = round(preview_time / dt)``.
        gi: integral gain ``G_i`` (scalar; multiplies ``Σ e``, m → m/s³).
        gx: state gain ``G_x``, shape (3,), multiplies ``[c, ċ, c̈]``.
        gp: preview gains ``G_p(1..N)``, shape (N,); ``gp[j-1]`` multiplies ``p_ref(k+j)``.
        p: stabilising DARE solution ``P`` of the augmented system, shape (4, 4).
        a: cart-table ``A``, shape (3, 3).
        b: cart-table ``B``, shape (3,).
        c: ZMP output row ``C = [1, 0, −h/g]``, shape (3,).

    All arrays are read-only.
    """

    dt: float
    height: float
    g: float
    q_e: float
    r: float
    n_preview: int
    gi: float
    gx: np.ndarray
    gp: np.ndarray
    p: np.ndarray
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray

    @property
    def preview_time(self) -> float:
        """Preview horizon actually used, ``N · dt`` in s."""
        return self.n_preview * self.dt

    @property
    def omega(self) -> float:
        """LIP natural frequency ``ω = √(g/h)`` in 1/s."""
        return math.sqrt(self.g / self.height)

    def augmented(self) -> tuple[np.ndarray, np.ndarray]:
        """Return the augmented error-system matrices ``(Ã, B̃)``, shapes (4, 4) and (4, 1)."""
        return _augmented(self.a, self.b, self.c)


def _augmented(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``Ã = [[1, CA], [0, A]]`` and ``B̃ = [CB; B]`` of the error system [e, Δxᵀ]ᵀ."""
    at = np.zeros((4, 4))
    at[0, 0] = 1.0
    at[0, 1:] = c @ a
    at[1:, 1:] = a
    bt = np.concatenate(([c @ b], b))[:, None]
    return at, bt


def compute_gains(
    dt: float,
    height: float,
    preview_time: float,
    q_e: float = 1.0,
    r: float = 1e-6,
    g: float = 9.81,
) -> PreviewGains:
    """Solve the DARE and compute ``G_i``, ``G_x`` and ``G_p(1..N)`` (see module docstring).

    Args:
        dt: sample time in s, > 0.
        height: CoM height in m, > 0.
        preview_time: preview horizon in s, ``>= dt``; ``N = round(preview_time / dt)``.
        q_e: weight on the squared ZMP error, > 0.
        r: weight on the squared jerk increment, > 0.
        g: gravitational acceleration in m/s², > 0.

    Raises:
        ValueError: if a parameter is not finite or outside its range (the message names it).
    """
    dt = _check_positive("dt", dt)
    height = _check_positive("height", height)
    preview_time = _check_positive("preview_time", preview_time)
    q_e = _check_positive("q_e", q_e)
    r = _check_positive("r", r)
    g = _check_positive("g", g)
    if preview_time < dt:
        raise ValueError(f"preview_time must be >= dt = {dt!r} s, got {preview_time!r}")
    n = max(1, round(preview_time / dt))

    a = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([dt**3 / 6.0, dt * dt / 2.0, dt])
    c = np.array([1.0, 0.0, -height / g])

    at, bt = _augmented(a, b, c)
    qt = np.diag([q_e, 0.0, 0.0, 0.0])

    p = solve_discrete_are(at, bt, qt, np.array([[r]]))
    p = 0.5 * (p + p.T)
    m = 1.0 / (r + float(bt[:, 0] @ p @ bt[:, 0]))
    k = m * (bt[:, 0] @ p @ at)  # (4,) = [G_i, G_x]
    acl_t = (at - bt @ k[None, :]).T

    gp = np.empty(n)
    v = p[:, 0].copy()  # (Ã_cᵀ)^{j-1} P Ĩ, with Ĩ = e_0
    bvec = bt[:, 0]
    for j in range(n):
        gp[j] = -m * float(bvec @ v)
        v = acl_t @ v

    return PreviewGains(
        dt=dt,
        height=height,
        g=g,
        q_e=q_e,
        r=r,
        n_preview=n,
        gi=float(k[0]),
        gx=_readonly(k[1:]),
        gp=_readonly(gp),
        p=_readonly(p),
        a=_readonly(a),
        b=_readonly(b),
        c=_readonly(c),
    )
