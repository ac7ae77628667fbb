"""The stabilizer's tick for N robots at once (the algorithm: :mod:`lipgym.control.stabilizer`).

Every input and state array has a leading N; each robot's support phase (double, single or no
contact, a loaded or unloaded foot, a measured ZMP or none) selects its terms by masked array
math, so the Python code never branches on one robot. The single-robot
:class:`lipgym.control.stabilizer.Stabilizer` is a batch of one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.control.stabilizer_config import StabilizerConfig
from lipgym.control.support import sole_clip, sole_frames, support_clip

__all__ = ["BatchStabilizer", "BatchStabilizerOutput", "BatchStabilizerState"]

_FLIP = np.array([-1.0, 1.0])  # (ry, rx) → (−ry, rx): the x and y of r × f_z
_LEFT = np.array([True, False])  # == the left contact: which foot takes zmp_d off double support
_HALVES = np.array([0.5, -0.5])  # the left and right foot's share of Δz


@dataclass
class BatchStabilizerState:
    """Integrator states of N robots' stabilizers (reset at the start of each one's episode).

    Attributes:
        values: (N, 7) per robot the ankle admittance angles (left pitch, left roll, right
            pitch, right roll) (rad), the foot height difference left minus right (m) and the
            CoM target offset (x, y) (m, world); :attr:`ankle`, :attr:`dz` and
            :attr:`com_offset` are views of it.
    """

    values: NDArray[np.float64]

    @classmethod
    def zero(cls, n: int) -> BatchStabilizerState:
        """All-zero states of ``n`` robots."""
        return cls(values=np.zeros((n, 7)))

    @property
    def ankle(self) -> NDArray[np.float64]:
        """(N, 2, 2) per foot, the (pitch, roll) admittance angles (rad)."""
        return self.values[:, :4].reshape(-1, 2, 2)

    @property
    def dz(self) -> NDArray[np.float64]:
        """(N,) foot height difference, left minus right (m)."""
        return self.values[:, 4]

    @property
    def com_offset(self) -> NDArray[np.float64]:
        """(N, 2) CoM target offset (m, world)."""
        return self.values[:, 5:]


@dataclass
class BatchStabilizerOutput:
    """N robots' tick (world frame, SI units): :class:`StabilizerOutput` with a leading N.

    Attributes:
        zmp_desired: (N, 2) after DCM feedback and clipping (m).
        cop_desired: (N, 2, 2) per foot (m).
        force_ratio: (N,) left foot's share of the vertical load.
        com_offset: (N, 2) (m).
        foot_dz: (N, 2) foot height offsets (m).
        ankle_offsets: (N, 2, 2) (pitch, roll) per foot (rad).
        hip_offsets: (N, 2, 2) (pitch, roll) per foot's hip (rad).
    """

    zmp_desired: NDArray[np.float64]
    cop_desired: NDArray[np.float64]
    force_ratio: NDArray[np.float64]
    com_offset: NDArray[np.float64]
    foot_dz: NDArray[np.float64]
    ankle_offsets: NDArray[np.float64]
    hip_offsets: NDArray[np.float64]


#: a tick's array inputs: name and the shapes allowed after the leading N (the first the usual)
_INPUTS = (
    ("zmp_ref", ((2,),)),
    ("dcm_ref", ((2,),)),
    ("com", ((3,), (2,))),
    ("com_vel", ((3,), (2,))),
    ("sole_centres", ((2, 3), (2, 2))),
    ("foot_yaws", ((2,),)),
    ("foot_fz", ((2,),)),
    ("foot_force", ((2, 3),)),
    ("foot_torque", ((2, 3),)),
    ("zmp_measured", ((2,),)),
    ("pelvis_tilt", ((2,),)),
    ("pelvis_tilt_rate", ((2,),)),
)


def _inputs(n: int, usual: tuple, *values: object) -> list[NDArray[np.float64]]:
    """``values`` (in ``_INPUTS``' order) as float arrays; a ValueError names a bad shape."""
    arrs = [np.asarray(v, dtype=float) for v in values]
    if tuple(a.shape for a in arrs) != usual:
        for (name, tails), a in zip(_INPUTS, arrs, strict=True):
            if a.shape[:1] != (n,) or a.shape[1:] not in tails:
                want = " or ".join(str((n, *t)) for t in tails)
                raise ValueError(f"{name} must have shape {want}, got {a.shape}")
    return arrs


class BatchStabilizer:
    """The stabilizer's tick (see the module docstring) for N robots; holds their states.

    Args:
        config: gains (shared by the N robots).
        sole_half_size: (2,) sole half length and width (m).
        dt: tick period (s).
        n: number of robots.
    """

    def __init__(
        self, config: StabilizerConfig, sole_half_size: NDArray[np.float64], dt: float, n: int
    ) -> None:
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be finite and > 0 s, got {dt}")
        if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        half = np.asarray(sole_half_size, dtype=float)
        if half.shape != (2,):
            raise ValueError(f"sole_half_size must have shape (2,), got {half.shape}")
        self.config = config
        self.half_size = half
        self.dt = float(dt)
        self.n = int(n)
        self._half = np.maximum(half - config.support_margin, 0.0)  # shrunk sole
        self._usual = tuple((self.n, *tails[0]) for _, tails in _INPUTS)
        c = config
        # the integrators' leak time constants (s) and bounds, in BatchStabilizerState's order
        self._leak = np.array(
            [[c.foot_damping_leak] * 4 + [c.force_diff_leak] + [c.com_admittance_leak] * 2] * self.n
        )
        self._ankle_leak = self._leak[:, :4].reshape(self.n, 2, 2)  # per step: loaded or not
        self._unloaded_leak = c.foot_damping_unloaded_leak
        self._limit = np.array(
            [c.foot_damping_limit] * 4 + [c.force_diff_limit] + [c.com_admittance_limit] * 2
        )
        self._low = -self._limit
        self.state = BatchStabilizerState.zero(self.n)

    def reset(self, mask: NDArray[np.bool_] | None = None) -> None:
        """Zero the states of every robot, or of those where ``mask`` (N,) bool is true."""
        if mask is None:
            self.state.values[...] = 0.0
            return
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != (self.n,):
            raise ValueError(f"mask must have shape {(self.n,)}, got {mask.shape}")
        self.state.values[mask] = 0.0

    def step(
        self,
        *,
        omega: float | NDArray[np.float64],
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
        attitude_gain: NDArray[np.float64] | None = None,
    ) -> BatchStabilizerOutput:
        """One tick of the N robots; advances their states.

        Every array has a leading N; world frame except the pelvis tilt.

        Args:
            omega: LIP natural frequency (1/s), a scalar or (N,).
            zmp_ref, dcm_ref: (N, 2) plan ZMP and DCM (m).
            com, com_vel: (N, 3) or (N, 2) measured CoM position (m) and velocity (m/s); only x
                and y are used.
            contact_plan: (N, 2) bool, the plan's left and right contacts.
            sole_centres: (N, 2, 3) or (N, 2, 2) measured sole centres (m).
            foot_yaws: (N, 2) feet yaws (rad).
            foot_fz: (N, 2) measured normal forces (N).
            foot_force, foot_torque: (N, 2, 3) measured contact wrench of each foot about its
                sole centre (N, N·m).
            zmp_measured: (N, 2) measured ZMP (m); NaN where there is none (no admittance).
            pelvis_tilt, pelvis_tilt_rate: (N, 2) pelvis (roll, pitch) (rad, rad/s).
            attitude_gain: (N,) ``k_att`` of each robot (rad/rad); None: the config's
                ``attitude_gain`` for all.

        Returns:
            The corrections, new arrays.

        Raises:
            ValueError: on an input whose shape does not match.
        """
        n, cfg, st, dt = self.n, self.config, self.state, self.dt
        v = _inputs(
            n,
            self._usual,
            zmp_ref,
            dcm_ref,
            com,
            com_vel,
            sole_centres,
            foot_yaws,
            foot_fz,
            foot_force,
            foot_torque,
            zmp_measured,
            pelvis_tilt,
            pelvis_tilt_rate,
        )
        zmp_ref, dcm_ref, com, com_vel, sole, yaws, fz, force, torque, zmp_meas, tilt, tilt_rate = v
        contact = np.asarray(contact_plan, dtype=bool)
        om = np.asarray(omega, dtype=float)
        if contact.shape != (n, 2) or om.shape not in ((), (n,)):
            raise ValueError(
                f"contact_plan must have shape {(n, 2)} and omega be a scalar or {(n,)}, got "
                f"{contact.shape} and {om.shape}"
            )
        if not cfg.enabled:
            return BatchStabilizerOutput(
                zmp_desired=zmp_ref.copy(),
                cop_desired=sole[:, :, :2].copy(),
                force_ratio=np.full(n, 0.5),
                com_offset=np.zeros((n, 2)),
                foot_dz=np.zeros((n, 2)),
                ankle_offsets=np.zeros((n, 2, 2)),
                hip_offsets=np.zeros((n, 2, 2)),
            )
        om = om[:, None] if om.ndim else float(om)
        # 1. DCM feedback, clipped to the support
        gain = 1.0 + cfg.dcm_gain / om
        zd = zmp_ref + gain * (com[:, :2] + com_vel[:, :2] / om - dcm_ref)
        cen = sole[:, :, :2]  # (N, 2, 2) per foot
        cs, nc = sole_frames(yaws)
        zmp_d = support_clip(zd, cen, cs, nc, contact, self._half)
        # 2. distribution: in double support α from the projection on the centres' segment and
        # each foot's CoP its centre plus the residual, clipped to its sole; else the stance
        # foot's (the right's without contact) CoP is zmp_d and the other's its centre
        both = contact[:, 0] & contact[:, 1]
        alpha = contact[:, 0].astype(float)
        cop = np.where((contact[:, :1] == _LEFT)[..., None], zmp_d[:, None], cen)
        if both.any():
            dc = cen[:, 0] - cen[:, 1]
            den = (dc * dc).sum(1)
            far = den > 1e-12
            ds = ((zmp_d - cen[:, 1]) * dc).sum(1) / np.where(far, den, 1.0)
            alpha = np.where(both, np.where(far, np.minimum(np.maximum(ds, 0.0), 1.0), 0.5), alpha)
            a2 = alpha[:, None]
            pts = cen + (zmp_d - (a2 * cen[:, 0] + (1 - a2) * cen[:, 1]))[:, None]
            inside, clamped = sole_clip(pts, cen, cs, nc, self._half)
            cop = np.where(both[:, None, None], np.where(inside[..., None], pts, clamped), cop)
        # the integrators x (N, 7) (ankle angles, Δz, CoM offset): ẋ = drive − x / leak
        # 3. foot damping on ankle (pitch, roll), torques about the sole centre: the error of
        # the measured torque against τ_des = r × f, r = (rx, ry, 0), about the sole's y and x;
        # an unloaded foot's angles only leak
        err = torque[:, :, :2] + (cop - cen)[..., ::-1] * _FLIP * force[:, :, 2:]
        loaded = (fz >= cfg.foot_damping_min_load)[..., None]
        damp = np.where(loaded, (err[..., :1] * nc + err[..., 1:] * cs) / cfg.foot_damping, 0.0)
        self._ankle_leak[...] = np.where(loaded, cfg.foot_damping_leak, self._unloaded_leak)
        # 4. foot force difference (double support only)
        total = fz[:, 0] + fz[:, 1]
        df = cfg.force_diff_gain * ((fz[:, 0] - fz[:, 1]) - (2 * alpha - 1) * total)
        # 5. CoM admittance, without a measured ZMP only the leak
        ok = np.isfinite(zmp_meas).all(1)[:, None]
        drive = np.concatenate(
            [
                damp.reshape(n, 4),
                np.where(both, df, 0.0)[:, None],
                np.where(ok, cfg.com_admittance * (zmp_meas - zmp_d), 0.0),
            ],
            1,
        )
        x = st.values
        x = np.minimum(np.maximum(x + dt * (drive - x / self._leak), self._low), self._limit)
        st.values[...] = x
        # 6. pelvis attitude feedback at the stance hip(s), by measured load share
        heavy = (total > 1.0)[:, None]
        share = np.where(heavy, fz / np.where(heavy, total[:, None], 1.0), 0.5)
        k_att = cfg.attitude_gain if attitude_gain is None else attitude_gain[:, None]
        fb = k_att * tilt + cfg.attitude_damping * tilt_rate  # (roll, pitch)
        return BatchStabilizerOutput(
            zmp_desired=zmp_d,
            cop_desired=cop,
            force_ratio=alpha,
            com_offset=x[:, 5:],
            foot_dz=x[:, 4:5] * _HALVES,
            ankle_offsets=x[:, :4].reshape(n, 2, 2),
            hip_offsets=share[..., None] * fb[:, None, ::-1],
        )
