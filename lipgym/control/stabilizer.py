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
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        for name in (
            "foot_damping",
            "foot_damping_leak",
            "foot_damping_unloaded_leak",
            "force_diff_leak",
            "com_admittance_leak",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v}")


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
        centres = np.asarray(sole_centres, dtype=float)[:, :2]
        dcm = com[:2] + com_vel[:2] / omega
        zmp_d = zmp_ref + (1.0 + cfg.dcm_gain / omega) * (dcm - dcm_ref)
        zmp_d = clip_to_support(
            zmp_d, centres, foot_yaws, self.half_size, contact_plan, cfg.support_margin
        )
        # 2. distribution
        cop = centres.copy()
        if contact_plan[0] and contact_plan[1]:
            d = centres[0] - centres[1]
            den = float(d @ d)
            alpha = 0.5 if den < 1e-12 else min(max(float((zmp_d - centres[1]) @ d) / den, 0), 1)
            resid = zmp_d - (alpha * centres[0] + (1 - alpha) * centres[1])
            for i in (0, 1):
                one = np.array([True, False]) if i == 0 else np.array([False, True])
                cop[i] = clip_to_support(
                    centres[i] + resid, centres, foot_yaws, self.half_size, one, cfg.support_margin
                )
        else:
            alpha = 1.0 if contact_plan[0] else 0.0
            i = 0 if contact_plan[0] else 1
            cop[i] = zmp_d
        # 3. foot damping on ankle pitch and roll, torques about the sole centre
        for i in (0, 1):
            c, s = math.cos(foot_yaws[i]), math.sin(foot_yaws[i])
            x_axis, y_axis = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
            if foot_fz[i] >= cfg.foot_damping_min_load:
                rx, ry = cop[i, 0] - centres[i, 0], cop[i, 1] - centres[i, 1]
                fx, fy, fz = foot_force[i]
                # τ_des = r × f with r = (rx, ry, 0) from the sole centre to the desired CoP
                err = foot_torque[i] - np.array([ry * fz, -rx * fz, rx * fy - ry * fx])
                rate = np.array([err @ y_axis, err @ x_axis]) / cfg.foot_damping
                rate -= st.ankle[i] / cfg.foot_damping_leak
            else:
                rate = -st.ankle[i] / cfg.foot_damping_unloaded_leak
            st.ankle[i] = np.clip(
                st.ankle[i] + dt * rate, -cfg.foot_damping_limit, cfg.foot_damping_limit
            )
        # 4. foot force difference (double support only)
        total = float(foot_fz[0] + foot_fz[1])
        dz_rate = -st.dz / cfg.force_diff_leak
        if contact_plan[0] and contact_plan[1]:
            df_des = (2 * alpha - 1) * total
            dz_rate += cfg.force_diff_gain * (float(foot_fz[0] - foot_fz[1]) - df_des)
        st.dz = float(np.clip(st.dz + dt * dz_rate, -cfg.force_diff_limit, cfg.force_diff_limit))
        # 5. CoM admittance
        if np.all(np.isfinite(zmp_measured)):
            rate2 = cfg.com_admittance * (zmp_measured - zmp_d)
        else:
            rate2 = np.zeros(2)
        rate2 = rate2 - st.com_offset / cfg.com_admittance_leak
        lim = cfg.com_admittance_limit
        st.com_offset = np.clip(st.com_offset + dt * rate2, -lim, lim)
        # 6. pelvis attitude feedback at the stance hip(s), by measured load share
        share = np.asarray(foot_fz, dtype=float) / total if total > 1.0 else np.full(2, 0.5)
        corr = cfg.attitude_gain * np.asarray(pelvis_tilt) + cfg.attitude_damping * np.asarray(
            pelvis_tilt_rate
        )  # (roll, pitch)
        hip = np.outer(share, [corr[1], corr[0]])  # (pitch, roll) per hip
        return StabilizerOutput(
            zmp_desired=zmp_d,
            cop_desired=cop,
            force_ratio=alpha,
            com_offset=st.com_offset.copy(),
            foot_dz=np.array([0.5 * st.dz, -0.5 * st.dz]),
            ankle_offsets=st.ankle.copy(),
            hip_offsets=hip,
        )
