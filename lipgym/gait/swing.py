"""Swing-foot trajectories: smooth lift-off and touch-down, zero velocity at contact.

Horizontal position and yaw follow a quintic between boundary states (position, velocity,
acceleration) at lift-off and touch-down, so a swing can be re-targeted mid-air from its current
state without a jump. Height follows ``z(u) = 64 H u³ (1 − u)³ − d u³(10 − 15u + 6u²)``,
``u = (t − t_lift)/T``: apex ``H`` at mid-swing, zero velocity and acceleration at both ends, and
an optional touch-down depth ``d`` below the ground. A swing re-timed in the air
(:meth:`SwingTrajectory.retime`, a landing moved earlier) follows quintics in all four from its
state at that instant to rest at the target, ``d`` below the ground, at the new landing time.

A swing may pass a via point (:meth:`SwingTrajectory.through`): the horizontal path is then two
quintics, the first to the via point at ``t_via`` with a velocity ``v_via`` and no acceleration,
the second from there to rest at the target — C² at the via point. The planner routes a swing
that way around the stance foot (:func:`keep_out_via`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["SwingTrajectory", "keep_out_via", "quintic_coeffs"]


def quintic_coeffs(
    p0: ArrayLike,
    v0: ArrayLike,
    a0: ArrayLike,
    p1: ArrayLike,
    duration: float,
    v1: ArrayLike | None = None,
) -> NDArray[np.float64]:
    """Coefficients (6, d) in local time of the quintic from (p0, v0, a0) to (p1, v1, 0)
    (``v1`` default 0: at rest)."""
    T = float(duration)
    p0, v0, a0, p1 = (np.asarray(x, dtype=float) for x in (p0, v0, a0, p1))
    if p0.ndim == 1 and p0.shape == v0.shape == a0.shape == p1.shape:
        return _quintic_rows(p0.tolist(), v0.tolist(), a0.tolist(), p1.tolist(), T, v1)
    d = p1 - p0 - v0 * T - 0.5 * a0 * T**2
    dv = -v0 - a0 * T
    if v1 is not None:
        dv = dv + np.asarray(v1, dtype=float)
    da = -a0
    c3 = (10 * d - 4 * dv * T + 0.5 * da * T**2) / T**3
    c4 = (-15 * d + 7 * dv * T - da * T**2) / T**4
    c5 = (6 * d - 3 * dv * T + 0.5 * da * T**2) / T**5
    return np.stack([p0, v0, 0.5 * a0, c3, c4, c5])


def _quintic_rows(p0, v0, a0, p1, T: float, v1) -> NDArray[np.float64]:
    """:func:`quintic_coeffs` of vectors given as lists of floats: the same operations, in the
    same order, per component (the same bits), without an array operation each."""
    v1 = None if v1 is None else np.asarray(v1, dtype=float)
    if v1 is not None and v1.shape != (len(p0),):
        v1 = np.broadcast_to(v1, (len(p0),))
    T2, T3, T4, T5 = T**2, T**3, T**4, T**5
    out = []
    for i, (x0, xv, xa, x1) in enumerate(zip(p0, v0, a0, p1, strict=True)):
        d = x1 - x0 - xv * T - 0.5 * xa * T2
        dv = -xv - xa * T
        if v1 is not None:
            dv = dv + float(v1[i])
        da = -xa
        out.append(
            (
                x0,
                xv,
                0.5 * xa,
                (10 * d - 4 * dv * T + 0.5 * da * T2) / T3,
                (-15 * d + 7 * dv * T - da * T2) / T4,
                (6 * d - 3 * dv * T + 0.5 * da * T2) / T5,
            )
        )
    return np.array(out).T.copy()


def _position(rows: list[list[float]], tau: float) -> NDArray[np.float64]:
    """(3,) position at local time ``tau`` of the quintic whose coefficient rows (one list per
    component, lowest degree first) are ``rows``: Horner's rule in plain floats (the operations
    of the array form, per component: the same bits)."""
    out = []
    for c in rows:
        p = c[5]
        for k in (4, 3, 2, 1, 0):
            p = p * tau + c[k]
        out.append(p)
    return np.array(out)


def _poly(rows: list[list[float]], tau: float) -> tuple[NDArray[np.float64], ...]:
    """(position, velocity, acceleration), each (d,), at local time ``tau`` of the quintic
    with coefficient rows ``rows`` (as :func:`_position`)."""
    ps, vs, accs = [], [], []
    for c in rows:
        p = c[5]
        v = 5 * c[5]
        a = 20 * c[5]
        for k in (4, 3, 2, 1, 0):
            p = p * tau + c[k]
        for k in (4, 3, 2, 1):
            v = v * tau + k * c[k]
        for k in (4, 3, 2):
            a = a * tau + k * (k - 1) * c[k]
        ps.append(p)
        vs.append(v)
        accs.append(a)
    return np.array(ps), np.array(vs), np.array(accs)


@dataclass(frozen=True, eq=False)
class SwingTrajectory:
    """One swing of one foot, sole centre in world (m) and yaw (rad), on ``[t_lift, t_land]``.

    Attributes:
        t_lift: lift-off time (s); ``t_start`` for a re-targeted swing.
        t_land: touch-down time (s).
        xy_yaw: (6, 3) quintic coefficients of (x, y, yaw) in local time ``t − t_lift``.
        height: apex height (m) above ground.
        depth: touch-down depth below the ground (m).
        t_z0: start of the vertical profile (s), the original lift-off time.
        z_quintic: (6,) quintic of the height in time ``t − t_z0`` once re-timed (else None:
            the apex profile above).
        t_via: start of the second horizontal piece (s; ``t_land`` for a swing of one piece).
        via_xy_yaw: (6, 3) quintic coefficients of (x, y, yaw) in local time ``t − t_via``
            from the via point to the landing (None: one piece).
    """

    t_lift: float
    t_land: float
    xy_yaw: NDArray[np.float64]
    height: float
    depth: float
    t_z0: float
    z_quintic: NDArray[np.float64] | None = None
    t_via: float = math.inf
    via_xy_yaw: NDArray[np.float64] | None = None
    _rows: list | None = field(default=None, repr=False, compare=False)
    _via_rows: list | None = field(default=None, repr=False, compare=False)

    @classmethod
    def between(
        cls,
        start: ArrayLike,
        target: ArrayLike,
        t_lift: float,
        t_land: float,
        height: float,
        depth: float = 0.0,
    ) -> SwingTrajectory:
        """From rest at ``start`` = (x, y, yaw) to rest at ``target``."""
        z = np.zeros(3)
        c = quintic_coeffs(start, z, z, target, t_land - t_lift)
        return cls(float(t_lift), float(t_land), c, float(height), float(depth), float(t_lift))

    def through(
        self, t: float, via: ArrayLike, t_via: float, v_via: ArrayLike, target: ArrayLike
    ) -> SwingTrajectory:
        """Same swing from its state at ``t`` through ``via`` = (x, y, yaw) at ``t_via`` with
        velocity ``v_via`` (m/s, rad/s) to rest at ``target`` at the same landing time."""
        if not self.t_lift <= t < t_via < self.t_land:
            raise ValueError(
                f"need t_lift <= t < t_via < t_land ({self.t_lift}, {self.t_land}), "
                f"got t = {t}, t_via = {t_via}"
            )
        p, v, a = self.state(t)
        c1 = quintic_coeffs(p, v, a, via, t_via - t, v1=v_via)
        c2 = quintic_coeffs(via, v_via, np.zeros(3), target, self.t_land - t_via)
        return SwingTrajectory(
            float(t),
            self.t_land,
            c1,
            self.height,
            self.depth,
            self.t_z0,
            self.z_quintic,
            float(t_via),
            c2,
        )

    def _coeff_rows(self, via: bool) -> list[list[float]]:
        """The (x, y, yaw) quintic's coefficients as one list of floats per component, of the
        via piece or of the first, converted once."""
        if via:
            rows = self._via_rows
            if rows is None:
                rows = self.via_xy_yaw.T.tolist()
                object.__setattr__(self, "_via_rows", rows)
        else:
            rows = self._rows
            if rows is None:
                rows = self.xy_yaw.T.tolist()
                object.__setattr__(self, "_rows", rows)
        return rows

    def state(self, t: float) -> tuple[NDArray[np.float64], ...]:
        """(x, y, yaw), their rates and accelerations at ``t`` inside the swing."""
        if self.via_xy_yaw is not None and t >= self.t_via:
            return _poly(self._coeff_rows(True), t - self.t_via)
        return _poly(self._coeff_rows(False), t - self.t_lift)

    def retarget(self, t: float, target: ArrayLike) -> SwingTrajectory:
        """Same swing from its state at ``t`` to a new ``target`` (C² in x, y, yaw)."""
        if not self.t_lift <= t < self.t_land:
            raise ValueError(f"t must be in [{self.t_lift}, {self.t_land}), got {t}")
        p, v, a = self.state(t)
        c = quintic_coeffs(p, v, a, target, self.t_land - t)
        return SwingTrajectory(
            float(t), self.t_land, c, self.height, self.depth, self.t_z0, self.z_quintic
        )

    def retime(self, t: float, t_land: float, target: ArrayLike | None = None) -> SwingTrajectory:
        """The swing from its state at ``t`` landing at ``t_land`` instead (at ``target``, default
        the same landing); C² at ``t`` in x, y, yaw and height, at rest at touch-down."""
        if not self.t_lift <= t < self.t_land:
            raise ValueError(f"t must be in [{self.t_lift}, {self.t_land}), got {t}")
        if not t < t_land:
            raise ValueError(f"t_land must be > t = {t}, got {t_land}")
        p, v, a = self.state(t)
        goal = self.target if target is None else np.asarray(target, dtype=float)
        c = quintic_coeffs(p, v, a, goal, t_land - t)
        z, zd, zdd = self._height(t)
        zc = quintic_coeffs([z], [zd], [zdd], [-self.depth], t_land - t)[:, 0]
        return SwingTrajectory(float(t), float(t_land), c, self.height, self.depth, float(t), zc)

    def _height(self, t: float) -> tuple[float, float, float]:
        """Height (m) and its first two time derivatives at ``t`` inside the swing."""
        if self.z_quintic is not None:
            p, v, a = _poly([self.z_quintic.tolist()], t - self.t_z0)
            return float(p[0]), float(v[0]), float(a[0])
        T = self.t_land - self.t_z0
        u = (t - self.t_z0) / T
        s, ds = u * (1.0 - u), 1.0 - 2.0 * u
        H, d = self.height, self.depth
        z = 64.0 * H * s**3 - d * u**3 * (10 - 15 * u + 6 * u**2)
        zu = 64.0 * H * 3 * s**2 * ds - d * 30 * u**2 * (1 - u) ** 2
        zuu = 64.0 * H * (6 * s * ds**2 - 6 * s**2) - d * 60 * u * (1 - u) * (1 - 2 * u)
        return z, zu / T, zuu / T**2

    def position(self, t: float) -> NDArray[np.float64]:
        """(x, y, yaw) at ``t`` inside the swing (what :meth:`state` gives first)."""
        if self.via_xy_yaw is not None and t >= self.t_via:
            return _position(self._coeff_rows(True), t - self.t_via)
        return _position(self._coeff_rows(False), t - self.t_lift)

    @property
    def target(self) -> NDArray[np.float64]:
        """Landing (x, y, yaw)."""
        if self.via_xy_yaw is not None:
            return _position(self._coeff_rows(True), self.t_land - self.t_via)
        return _position(self._coeff_rows(False), self.t_land - self.t_lift)

    def evaluate(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """``(pose, rate)``: (x, y, z, yaw) and their time derivatives at ``t`` (clamped)."""
        tc = min(max(float(t), self.t_lift), self.t_land)
        inside = self.t_lift <= t <= self.t_land
        if tc >= self.t_via:
            tau, rows = tc - self.t_via, self._coeff_rows(True)
        else:
            tau, rows = tc - self.t_lift, self._coeff_rows(False)
        pos, vel = [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]
        for k, c in enumerate(rows):  # plain-float Horner: this runs every control tick
            p = c[5]
            v = 5.0 * c[5]
            for i in (4, 3, 2, 1):
                p = p * tau + c[i]
                v = v * tau + i * c[i]
            p = p * tau + c[0]
            pos[3 if k == 2 else k] = p
            vel[3 if k == 2 else k] = v if inside else 0.0
        z, zd, _ = self._height(tc)
        pos[2], vel[2] = z, (zd if inside else 0.0)
        return np.array(pos), np.array(vel)


def _enters(a: NDArray[np.float64], b: NDArray[np.float64], length: float, width: float) -> bool:
    """Whether the segment ``a → b`` (stance frame: forward, lateral on the swing's own side)
    passes through the keep-out ``|forward| < length, lateral < width``."""
    lo, hi = 0.0, 1.0
    (a0, a1), (b0, b1) = a.tolist(), b.tolist()  # floats: the same arithmetic, no array ops
    d0, d1 = b0 - a0, b1 - a1
    length, width = length - 1e-9, width - 1e-9  # a path along its edge keeps clear
    # each constraint as c0 + c1 λ < 0
    for c0, c1 in ((a0 - length, d0), (-a0 - length, -d0), (a1 - width, d1)):
        if abs(c1) < 1e-12:
            if c0 >= 0.0:
                return False
            continue
        lam = -c0 / c1
        if c1 > 0.0:
            hi = min(hi, lam)
        else:
            lo = max(lo, lam)
        if lo >= hi:
            return False
    return True


def keep_out_via(
    foot: ArrayLike,
    target: ArrayLike,
    stance: ArrayLike,
    side: float,
    length: float,
    width: float,
) -> NDArray[np.float64] | None:
    """The via point (x, y) (m, world) a swing from ``foot`` to ``target`` (x, y) takes to keep
    clear of the stance leg, or None where the straight path is clear.

    The keep-out is a band around the stance foot at ``stance`` = (x, y, yaw): less than
    ``length`` ahead of or behind it and less than ``width`` out on the swinging foot's own side
    (``side`` +1 for the left foot, −1 for the right) or anywhere across it. A path through it
    goes by the nearer of its two outer corners (front or back) that both legs of the path keep
    clear of, so a landing close in front of (or behind) the stance foot, or across its line, is
    reached without crossing through the stance leg.
    """
    sx, sy, yaw = (float(v) for v in stance)
    c, s = math.cos(yaw), math.sin(yaw)

    def local(p: ArrayLike) -> NDArray[np.float64]:
        dx, dy = float(p[0]) - sx, float(p[1]) - sy
        return np.array([c * dx + s * dy, side * (-s * dx + c * dy)])

    a, b = local(foot), local(target)
    if not _enters(a, b, length, width):
        return None
    best, best_cost = None, math.inf
    for u in (length, -length):  # a corner both legs of the path keep clear of, the shorter
        q = np.array([u, width])
        cost = float(np.hypot(*(q - a)) + np.hypot(*(b - q)))
        if _enters(a, q, length, width) or _enters(q, b, length, width):
            cost += 1e3
        if cost < best_cost:
            best, best_cost = q, cost
    u, w = best
    return np.array([sx + c * u - s * side * w, sy + s * u + c * side * w])
