"""LIP tracking stabilizer for a position-controlled humanoid (Kajita et al. 2010 style).

One tick turns the plan's references and the measured state into small corrections of the
whole-body IK targets and joint targets:

1. **DCM feedback** — the DCM form of eq. (17): ``zmp_d = zmp_ref + (1 + k/ω)(ξ − ξ_ref)``, with
   ``ξ = x_c + ẋ_c/ω`` (eq. 20), clipped inside the support polygon (a margin in from the soles).
2. **ZMP distribution** — in double support the force ratio ``α`` (left share) from projecting
   ``zmp_d`` on the segment between the sole centres; each foot's desired CoP is its sole centre
   plus the shared residual offset, clipped to the sole.
3. **Foot damping** — ankle admittance on pitch and roll: ``θ̇ = (τ_meas − τ_des)/D − θ/T`` with the
   torques about each ankle axis through the sole centre, ``τ_des`` from the desired CoP and the
   measured force; only for a loaded foot, otherwise ``θ`` decays.
4. **Foot force difference** (double support) — ``Δż = K_f (Δf_meas − Δf_des) − Δz/T_z`` on the
   difference of the two foot heights, ``Δf = f_left − f_right``.
5. **CoM admittance** — a CoM target offset ``δ̇ = K_c (zmp_meas − zmp_d) − δ/T_c``.
6. **Pelvis attitude feedback** at the stance hip(s): pitch and roll targets get
   ``k_att φ + d_att φ̇``, weighted by each foot's measured load share.

Frames: world for positions and forces; the ankle and hip corrections are joint angle offsets
(rad) in the leg joints' own sense.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.errors import ConfigError

_ONLY = (np.array([True, False]), np.array([False, True]))

__all__ = [
    "Stabilizer",
    "StabilizerConfig",
    "StabilizerOutput",
    "StabilizerState",
    "clip_to_support",
]


@dataclass(frozen=True)
class StabilizerConfig:
    """Gains of the stabilizer (SI units). The defaults walk the G1 (docs/walking.md).

    Attributes:
        dcm_gain: ``k`` of the DCM feedback (1/s).
        support_margin: the desired ZMP stays this far inside the sole edges (m).
        foot_damping: ``D`` (N·m·s/rad) of the ankle admittance.
        foot_damping_leak: ``T`` (s), the admittance angle's return to zero.
        foot_damping_limit: |θ| bound (rad).
        foot_damping_min_load: below this normal force the foot is unloaded (N).
        foot_damping_unloaded_leak: decay time of θ on an unloaded foot (s).
        force_diff_gain: ``K_f`` (m/(N·s)).
        force_diff_leak: ``T_z`` (s).
        force_diff_limit: |Δz| bound (m).
        com_admittance: ``K_c`` (1/s).
        com_admittance_leak: ``T_c`` (s).
        com_admittance_limit: |δ| bound per axis (m).
        attitude_gain: ``k_att`` (rad/rad).
        attitude_damping: ``d_att`` (s).
        enabled: master switch (False: pass the plan through untouched).
    """

    dcm_gain: float = 3.0
    support_margin: float = 0.005
    foot_damping: float = 10.0
    foot_damping_leak: float = 1.0
    foot_damping_limit: float = 0.15
    foot_damping_min_load: float = 20.0
    foot_damping_unloaded_leak: float = 0.1
    force_diff_gain: float = 2e-4
    force_diff_leak: float = 1.0
    force_diff_limit: float = 0.03
    com_admittance: float = 1.0
    com_admittance_leak: float = 0.5
    com_admittance_limit: float = 0.05
    attitude_gain: float = 3.0
    attitude_damping: float = 0.1
    enabled: bool = True

    def __post_init__(self) -> None:
        for name in (
            "dcm_gain",
            "support_margin",
            "foot_damping_limit",
            "force_diff_gain",
            "force_diff_limit",
            "com_admittance",
            "com_admittance_limit",
            "attitude_gain",
            "attitude_damping",
            "foot_damping_min_load",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {v}")
        for name in (
            "foot_damping",
            "foot_damping_leak",
            "foot_damping_unloaded_leak",
            "force_diff_leak",
            "com_admittance_leak",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v}")


def clip_to_support(
    point: NDArray[np.float64],
    centres: NDArray[np.float64],
    yaws: NDArray[np.float64],
    half_size: NDArray[np.float64],
    contact: NDArray[np.bool_],
    margin: float,
) -> NDArray[np.float64]:
    """Closest point to ``point`` (2,) in the convex hull of the soles in contact, shrunk by margin.

    Args:
        centres: (2, 2) sole centres (m); yaws: (2,) (rad); half_size: (2,) sole half length and
            width (m); contact: (2,) which soles count.
    """
    hx, hy = max(half_size[0] - margin, 0.0), max(half_size[1] - margin, 0.0)
    px, py = float(point[0]), float(point[1])
    feet = [i for i in (0, 1) if contact[i]]
    if not feet:
        return np.array([px, py])
    boxes = []
    for i in feet:  # point in each sole's frame; inside a sole → done
        c, s = math.cos(yaws[i]), math.sin(yaws[i])
        cx, cy = float(centres[i][0]), float(centres[i][1])
        lx, ly = c * (px - cx) + s * (py - cy), -s * (px - cx) + c * (py - cy)
        if abs(lx) <= hx and abs(ly) <= hy:
            return np.array([px, py])
        boxes.append((c, s, cx, cy, lx, ly))
    if len(boxes) == 1:  # clip to the rectangle in its own frame
        c, s, cx, cy, lx, ly = boxes[0]
        lx, ly = min(max(lx, -hx), hx), min(max(ly, -hy), hy)
        return np.array([cx + c * lx - s * ly, cy + s * lx + c * ly])
    corners = [
        (cx + c * sx - s * sy, cy + s * sx + c * sy)
        for c, s, cx, cy, _, _ in boxes
        for sx, sy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))
    ]
    return _closest_in_polygon(np.array([px, py]), _convex_hull(np.array(corners)))


def _convex_hull(pts: NDArray[np.float64]) -> NDArray[np.float64]:
    """Monotone-chain hull, counter-clockwise."""
    order = sorted(map(tuple, pts))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in order:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(order):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def _closest_in_polygon(p: NDArray[np.float64], poly: NDArray[np.float64]) -> NDArray[np.float64]:
    n = len(poly)
    inside = True
    best, best_d = p, math.inf
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        e = b - a
        if e[0] * (p[1] - a[1]) - e[1] * (p[0] - a[0]) < 0:
            inside = False
        den = float(e @ e)
        u = 0.0 if den == 0 else min(max(float((p - a) @ e) / den, 0.0), 1.0)
        q = a + u * e
        d = float((p - q) @ (p - q))
        if d < best_d:
            best, best_d = q, d
    return p.copy() if inside else np.asarray(best, dtype=float)


@dataclass
class StabilizerState:
    """Integrator states of the stabilizer (reset at the start of an episode)."""

    ankle: NDArray[np.float64]  # (2, 2): per foot, (pitch, roll) admittance angles (rad)
    dz: float = 0.0  # foot height difference, left minus right (m)
    com_offset: NDArray[np.float64] | None = None  # (2,) CoM target offset (m)

    @classmethod
    def zero(cls) -> StabilizerState:
        return cls(ankle=np.zeros((2, 2)), dz=0.0, com_offset=np.zeros(2))


@dataclass
class StabilizerOutput:
    """One tick's corrections and the internal references (world frame, SI units)."""

    zmp_desired: NDArray[np.float64]  # (2,) after DCM feedback and clipping
    cop_desired: NDArray[np.float64]  # (2, 2) per foot
    force_ratio: float  # left foot's share of the vertical load
    com_offset: NDArray[np.float64]  # (2,)
    foot_dz: NDArray[np.float64]  # (2,) foot height offsets (m)
    ankle_offsets: NDArray[np.float64]  # (2, 2) (pitch, roll) per foot (rad)
    hip_offsets: NDArray[np.float64]  # (2, 2) (pitch, roll) per foot's hip (rad)


class Stabilizer:
    """The stabilizer's tick (see the module docstring); holds the integrator states.

    Args:
        config: gains.
        sole_half_size: (2,) sole half length and width (m).
        dt: tick period (s).
    """

    def __init__(
        self, config: StabilizerConfig, sole_half_size: NDArray[np.float64], dt: float
    ) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt}")
        self.config = config
        self.half_size = np.asarray(sole_half_size, dtype=float)
        self.dt = float(dt)
        self.state = StabilizerState.zero()

    def reset(self) -> None:
        self.state = StabilizerState.zero()

    def step(
        self,
        *,
        omega: float,
        zmp_ref: NDArray[np.float64],
        dcm_ref: NDArray[np.float64],
        com: NDArray[np.float64],
        com_vel: NDArray[np.float64],
        contact_plan: NDArray[np.bool_],
        sole_centres: NDArray[np.float64],
        foot_yaws: NDArray[np.float64],
        foot_fz: NDArray[np.float64],
        foot_force: NDArray[np.float64],
        foot_torque: NDArray[np.float64],
        zmp_measured: NDArray[np.float64],
        pelvis_tilt: NDArray[np.float64],
        pelvis_tilt_rate: NDArray[np.float64],
    ) -> StabilizerOutput:
        """One tick. All arrays are world-frame except the pelvis tilt (roll, pitch) (rad, rad/s).

        ``sole_centres`` (2, 2) measured sole centres, ``foot_fz`` (2,), ``foot_force`` (2, 3) and
        ``foot_torque`` (2, 3) the measured contact wrench of each foot about its sole centre.
        """
        cfg, st, dt = self.config, self.state, self.dt
        if not cfg.enabled:
            return StabilizerOutput(
                zmp_desired=np.asarray(zmp_ref, dtype=float),
                cop_desired=np.asarray(sole_centres, dtype=float)[:, :2].copy(),
                force_ratio=0.5,
                com_offset=np.zeros(2),
                foot_dz=np.zeros(2),
                ankle_offsets=np.zeros((2, 2)),
                hip_offsets=np.zeros((2, 2)),
            )
        # Plain floats below: this runs every control tick and numpy is slow on 2-vectors.
        contact = (bool(contact_plan[0]), bool(contact_plan[1]))
        cen = [(float(sole_centres[i][0]), float(sole_centres[i][1])) for i in (0, 1)]
        yaws = (float(foot_yaws[0]), float(foot_yaws[1]))
        fz = (float(foot_fz[0]), float(foot_fz[1]))
        gain = 1.0 + cfg.dcm_gain / omega
        zd = [
            float(zmp_ref[k])
            + gain * (float(com[k]) + float(com_vel[k]) / omega - float(dcm_ref[k]))
            for k in (0, 1)
        ]
        centres = np.array(cen)
        zmp_d = clip_to_support(
            np.array(zd), centres, foot_yaws, self.half_size, contact_plan, cfg.support_margin
        )
        zx, zy = float(zmp_d[0]), float(zmp_d[1])
        # 2. distribution
        cop = [list(cen[0]), list(cen[1])]
        if contact[0] and contact[1]:
            dx, dy = cen[0][0] - cen[1][0], cen[0][1] - cen[1][1]
            den = dx * dx + dy * dy
            alpha = 0.5
            if den > 1e-12:
                alpha = min(max(((zx - cen[1][0]) * dx + (zy - cen[1][1]) * dy) / den, 0.0), 1.0)
            rx = zx - (alpha * cen[0][0] + (1 - alpha) * cen[1][0])
            ry = zy - (alpha * cen[0][1] + (1 - alpha) * cen[1][1])
            for i in (0, 1):
                one = _ONLY[i]
                p = clip_to_support(
                    (cen[i][0] + rx, cen[i][1] + ry),
                    centres,
                    foot_yaws,
                    self.half_size,
                    one,
                    cfg.support_margin,
                )
                cop[i] = [float(p[0]), float(p[1])]
        else:
            alpha = 1.0 if contact[0] else 0.0
            cop[0 if contact[0] else 1] = [zx, zy]
        # 3. foot damping on ankle pitch and roll, torques about the sole centre
        lim = cfg.foot_damping_limit
        for i in (0, 1):
            a_p, a_r = float(st.ankle[i, 0]), float(st.ankle[i, 1])
            if fz[i] >= cfg.foot_damping_min_load:
                c, s = math.cos(yaws[i]), math.sin(yaws[i])
                rx, ry = cop[i][0] - cen[i][0], cop[i][1] - cen[i][1]
                fzz = float(foot_force[i][2])
                tx, ty = float(foot_torque[i][0]), float(foot_torque[i][1])
                # error of the measured torque against τ_des = r × f, r = (rx, ry, 0)
                ex, ey = tx - ry * fzz, ty + rx * fzz
                rate_p = (-s * ex + c * ey) / cfg.foot_damping - a_p / cfg.foot_damping_leak
                rate_r = (c * ex + s * ey) / cfg.foot_damping - a_r / cfg.foot_damping_leak
            else:
                rate_p = -a_p / cfg.foot_damping_unloaded_leak
                rate_r = -a_r / cfg.foot_damping_unloaded_leak
            st.ankle[i, 0] = min(max(a_p + dt * rate_p, -lim), lim)
            st.ankle[i, 1] = min(max(a_r + dt * rate_r, -lim), lim)
        # 4. foot force difference (double support only)
        total = fz[0] + fz[1]
        dz_rate = -st.dz / cfg.force_diff_leak
        if contact[0] and contact[1]:
            df_des = (2 * alpha - 1) * total
            dz_rate += cfg.force_diff_gain * ((fz[0] - fz[1]) - df_des)
        lim = cfg.force_diff_limit
        st.dz = min(max(st.dz + dt * dz_rate, -lim), lim)
        # 5. CoM admittance
        mx, my = float(zmp_measured[0]), float(zmp_measured[1])
        ok = math.isfinite(mx) and math.isfinite(my)
        lim = cfg.com_admittance_limit
        for k, (zm, zdk) in enumerate(((mx, zx), (my, zy))):
            off = float(st.com_offset[k])
            rate = (cfg.com_admittance * (zm - zdk) if ok else 0.0) - off / cfg.com_admittance_leak
            st.com_offset[k] = min(max(off + dt * rate, -lim), lim)
        # 6. pelvis attitude feedback at the stance hip(s), by measured load share
        share = (fz[0] / total, fz[1] / total) if total > 1.0 else (0.5, 0.5)
        c_roll = cfg.attitude_gain * float(pelvis_tilt[0]) + cfg.attitude_damping * float(
            pelvis_tilt_rate[0]
        )
        c_pitch = cfg.attitude_gain * float(pelvis_tilt[1]) + cfg.attitude_damping * float(
            pelvis_tilt_rate[1]
        )
        hip = np.array(
            [[share[0] * c_pitch, share[0] * c_roll], [share[1] * c_pitch, share[1] * c_roll]]
        )
        return StabilizerOutput(
            zmp_desired=np.array([zx, zy]),
            cop_desired=np.array(cop),
            force_ratio=alpha,
            com_offset=st.com_offset.copy(),
            foot_dz=np.array([0.5 * st.dz, -0.5 * st.dz]),
            ankle_offsets=st.ankle.copy(),
            hip_offsets=hip,
        )
