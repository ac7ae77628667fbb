r"""ZMP preview control (Kajita et al. 2003), the classic CoM pattern-generation baseline.

Reference: S. Kajita, F. Kanehiro, K. Kaneko, K. Fujiwara, K. Harada, K. Yokoi, H. Hirukawa,
"Biped walking pattern generation by using preview control of zero-moment point", ICRA 2003;
the optimal preview servo it uses is T. Katayama, T. Ohki, T. Inoue, T. Kato, "Design of an
optimal controller for a discrete-time system subject to previewable demand", Int. J. Control
41(3), 1985.

One :class:`PreviewController` handles one horizontal axis (sagittal *or* lateral); run one per
axis. Everything is in SI units: seconds, metres, m/s, m/s², m/s³. The model, the cost and the
gains (``G_i``, ``G_x``, ``G_p``) are derived in :mod:`lipgym.lip.preview_gains`; the control law
they give (Kajita 2003, eq. (9)) is::

    u(k) = −G_i Σ_{i=0}^{k} e(i) − G_x x(k) − Σ_{j=1}^{N} G_p(j) p_ref(k+j),

with the ZMP error ``e = p − p_ref`` and the cart-table state ``x = [c, ċ, c̈]ᵀ``.

Relation to stable inversion
----------------------------
The seed paper (*Inversion-based gait generation for humanoid robots*, Sec. IV-D) notes that in
the limit ``R → 0`` and infinite preview ``T_preview → ∞`` the CoM produced by this controller
coincides with the *bounded* (stable-inversion) CoM trajectory

    c(t) = (x_u*(t) + x_s(t)) / 2,   x_u*(t) = ω ∫_0^∞ e^{−ωτ} p_ref(t+τ) dτ,
    ẋ_s = −ω x_s + ω p_ref,           with x_s(0) = 0,   ω = √(g/h),

(eqs. (11)–(15) there); a finite preview truncates the integral defining ``x_u*``, so the gap to
the bounded trajectory shrinks roughly like ``e^{−ω T_preview}``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from lipgym.lip.preview_gains import PreviewGains, compute_gains

__all__ = ["PreviewController", "PreviewGains", "compute_gains"]


def _check_state(name: str, x0: Sequence[float] | np.ndarray) -> np.ndarray:
    try:
        x = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be 3 finite numbers [c, ċ, c̈] (m, m/s, m/s²), got {x0!r}"
        ) from None
    if x.shape != (3,) or not np.all(np.isfinite(x)):
        raise ValueError(f"{name} must be 3 finite numbers [c, ċ, c̈] (m, m/s, m/s²), got {x0!r}")
    return x


class PreviewController:
    """Kajita 2003 ZMP preview servo for one axis, with its integral-of-error state.

    Timing convention: the controller holds the state ``x(k)`` at ``t_k = t_0 + k·dt`` and the
    error sum ``Σ_{i=0}^{k} e(i)``. One call to :meth:`step` takes the preview
    ``[p_ref(k+1), …, p_ref(k+N)]``, applies the jerk ``u(k)`` over ``[t_k, t_{k+1})`` and
    returns ``x(k+1)``; ``p_ref(k+1)`` (the first preview sample) is then used for the error
    ``e(k+1)`` that enters the next tick.

    Args:
        dt: sample time in s, > 0.
        height: constant CoM height ``h`` in m, > 0.
        preview_time: preview horizon in s, ``>= dt``; ``N = round(preview_time / dt)`` samples.
        q_e: weight ``Q_e`` on the squared ZMP error, > 0.
        r: weight ``R`` on the squared jerk increment ``Δu``, > 0 (Kajita used 1e-6 with
            ``Q_e = 1``, ``dt = 5 ms``, ``T_preview = 1.6 s``).
        g: gravitational acceleration in m/s², > 0.
        x0: initial state ``[c, ċ, c̈]`` in m, m/s, m/s².
        zmp_ref0: reference ``p_ref(0)`` at the initial sample in m; ``None`` means ``C x0``
            (zero initial error). See :meth:`reset`.

    Raises:
        ValueError: for a non-finite or out-of-range parameter (the message names it).
    """

    def __init__(
        self,
        dt: float,
        height: float,
        preview_time: float,
        q_e: float = 1.0,
        r: float = 1e-6,
        g: float = 9.81,
        x0: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        zmp_ref0: float | None = None,
    ) -> None:
        x0_checked = _check_state("x0", x0)
        self._gains = compute_gains(dt, height, preview_time, q_e=q_e, r=r, g=g)
        gn = self._gains
        self._n = gn.n_preview
        self._gp = np.array(gn.gp)  # private contiguous copy for the hot loop
        self._gi = gn.gi
        self._gx0, self._gx1, self._gx2 = (float(v) for v in gn.gx)
        self._dt = gn.dt
        self._dt2 = gn.dt * gn.dt / 2.0
        self._dt3 = gn.dt**3 / 6.0
        self._hg = gn.height / gn.g
        # Offset that makes standing still at the reference an exact equilibrium (see reset()).
        self._bias_per_m = -(float(gn.gx[0]) + float(np.sum(gn.gp))) / gn.gi
        self._x0 = x0_checked
        self._c = self._v = self._a = self._esum = self._u = 0.0
        self.reset(self._x0, zmp_ref0)

    # ------------------------------------------------------------------ properties
    @property
    def gains(self) -> PreviewGains:
        """The precomputed :class:`PreviewGains`."""
        return self._gains

    @property
    def n_preview(self) -> int:
        """Number of preview samples ``N`` that :meth:`step` expects."""
        return self._n

    @property
    def state(self) -> np.ndarray:
        """Copy of the current state ``[c, ċ, c̈]`` (m, m/s, m/s²), shape (3,)."""
        return np.array([self._c, self._v, self._a])

    @property
    def zmp(self) -> float:
        """Current cart-table ZMP ``p = C x = c − (h/g) c̈`` in m."""
        return self._c - self._hg * self._a

    @property
    def error_sum(self) -> float:
        """Integral state ``Σ_{i=0}^{k} e(i)`` in m (including the initial offset of reset())."""
        return self._esum

    @property
    def jerk(self) -> float:
        """Jerk ``u(k)`` in m/s³ applied by the last :meth:`step` (0 after a reset)."""
        return self._u

    # ------------------------------------------------------------------ control
    def reset(
        self,
        x0: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0),
        zmp_ref0: float | None = None,
    ) -> None:
        """Reset the state to ``x0`` and the integral state to ``e(0)`` plus an offset.

        The error sum starts at ``Σ = e(0) + s₀`` with ``e(0) = C x0 − p_ref(0)`` and
        ``s₀ = −(G_x[0] + Σ_j G_p(j)) p_ref(0) / G_i``. The offset ``s₀`` makes "standing still
        over the reference" (``x0 = [p̄, 0, 0]``, ``p_ref ≡ p̄``) an exact equilibrium, which the
        truncated preview otherwise breaks; for ``p_ref(0) = 0`` (the textbook case) it is 0 and
        the law is exactly Kajita's.

        Args:
            x0: state ``[c, ċ, c̈]`` in m, m/s, m/s².
            zmp_ref0: reference ZMP ``p_ref(0)`` in m; ``None`` means ``C x0``.

        Raises:
            ValueError: if ``x0`` is not 3 finite numbers or ``zmp_ref0`` is not finite.
        """
        x = _check_state("x0", x0)
        c, v, a = (float(t) for t in x)
        p0 = c - self._hg * a
        if zmp_ref0 is None:
            pref0 = p0
        else:
            try:
                pref0 = float(zmp_ref0)
            except (TypeError, ValueError):
                pref0 = math.nan
            if not math.isfinite(pref0):
                raise ValueError(f"zmp_ref0 must be a finite number (m) or None, got {zmp_ref0!r}")
        self._c, self._v, self._a = c, v, a
        self._esum = (p0 - pref0) + self._bias_per_m * pref0
        self._u = 0.0

    def step(self, zmp_preview: np.ndarray) -> np.ndarray:
        """Advance one tick ``k → k+1`` and return the new state ``x(k+1)``.

        Computes ``u(k) = −G_i Σ_{i≤k} e(i) − G_x x(k) − Σ_{j=1}^{N} G_p(j) p_ref(k+j)``, applies
        it over ``[t_k, t_{k+1})`` (``x(k+1) = A x(k) + B u(k)``), then adds
        ``e(k+1) = C x(k+1) − p_ref(k+1)`` to the error sum.

        Args:
            zmp_preview: future reference ZMP in m, shape ``(N,)``:
                ``zmp_preview[j-1] = p_ref(k+j)`` for ``j = 1 … N``, i.e. the samples at
                ``t_{k+1} … t_{k+N}`` (the *next* sample first, not the current one).

        Returns:
            New state ``[c, ċ, c̈]`` at ``t_{k+1}`` (m, m/s, m/s²), shape (3,).

        Raises:
            ValueError: if ``zmp_preview`` does not have shape ``(N,)`` or is not all finite
                (the state is left unchanged).
        """
        if type(zmp_preview) is not np.ndarray:
            zmp_preview = np.asarray(zmp_preview, dtype=float)
        if zmp_preview.shape != (self._n,):
            raise ValueError(
                f"zmp_preview must have shape ({self._n},) = N preview samples "
                f"p_ref(k+1..k+N), got shape {zmp_preview.shape}"
            )
        ff = float(self._gp @ zmp_preview)
        if not math.isfinite(ff):
            raise ValueError("zmp_preview must contain only finite values (m)")
        self._advance(ff, float(zmp_preview[0]))
        return np.array([self._c, self._v, self._a])

    def _advance(self, ff: float, pref_next: float) -> None:
        """One tick given the preview term ``ff = Σ G_p(j) p_ref(k+j)`` and ``p_ref(k+1)``."""
        c, v, a = self._c, self._v, self._a
        u = -self._gi * self._esum - (self._gx0 * c + self._gx1 * v + self._gx2 * a) - ff
        dt = self._dt
        c = c + dt * v + self._dt2 * a + self._dt3 * u
        v = v + dt * a + self._dt2 * u
        a = a + dt * u
        self._c, self._v, self._a, self._u = c, v, a, u
        self._esum += (c - self._hg * a) - pref_next

    def simulate(
        self,
        zmp_ref: np.ndarray,
        x0: Sequence[float] | np.ndarray | None = None,
        t0: float = 0.0,
    ) -> dict[str, np.ndarray]:
        """Run the controller over a whole reference and return the trajectories.

        The controller is first reset to ``x0`` (default: the ``x0`` given at construction)
        with ``p_ref(0) = zmp_ref[0]``; it then takes ``K − 1`` steps for ``K = len(zmp_ref)``.
        For the preview window the reference is padded at the end with ``N`` copies of its last
        value. The controller is left in the final state ``x(K−1)``.

        Args:
            zmp_ref: reference ZMP in m sampled at ``t_k = t0 + k·dt``, ``k = 0 … K−1``, K >= 1.
            x0: initial state ``[c, ċ, c̈]``; ``None`` uses the constructor's ``x0``.
            t0: time of the first sample in s.

        Returns:
            Dict of arrays of length K (sample k at ``t_k``): ``"t"`` (s), ``"com"`` (m),
            ``"vel"`` (m/s), ``"acc"`` (m/s²), ``"zmp"`` (``C x(k)``, m), ``"zmp_ref"`` (m);
            and ``"jerk"`` (m/s³) of length K − 1, ``jerk[k] = u(k)`` held on ``[t_k, t_{k+1})``.

        Raises:
            ValueError: if ``zmp_ref`` is not a non-empty finite 1-D array, or ``x0``/``t0`` is
                invalid.
        """
        ref = np.asarray(zmp_ref, dtype=float)
        if ref.ndim != 1 or ref.size < 1 or not np.all(np.isfinite(ref)):
            raise ValueError(
                f"zmp_ref must be a non-empty 1-D array of finite values (m), got shape {ref.shape}"
            )
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"t0 must be a finite time in s, got {t0!r}")
        self.reset(self._x0 if x0 is None else x0, zmp_ref0=float(ref[0]))

        k_len = ref.size
        n = self._n
        padded = np.concatenate((ref, np.full(n, ref[-1])))
        # ff[k] = Σ_{j=1}^{N} G_p(j) p_ref(k+j) for k = 0 … K−2, all at once.
        windows = np.lib.stride_tricks.sliding_window_view(padded[1:], n)[: k_len - 1]
        ff = windows @ self._gp

        out = np.empty((k_len, 3))
        jerk = np.empty(k_len - 1)
        out[0] = (self._c, self._v, self._a)
        advance = self._advance
        for k in range(k_len - 1):
            advance(float(ff[k]), float(ref[k + 1]))
            out[k + 1] = (self._c, self._v, self._a)
            jerk[k] = self._u
        return {
            "t": t0 + self._dt * np.arange(k_len),
            "com": out[:, 0].copy(),
            "vel": out[:, 1].copy(),
            "acc": out[:, 2].copy(),
            "zmp": out[:, 0] - self._hg * out[:, 2],
            "zmp_ref": ref.copy(),
            "jerk": jerk,
        }
