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

:class:`BatchStabilizer` runs the tick for N robots at once on arrays with a leading N, every
support phase (double, single, no contact; loaded or unloaded foot; no measured ZMP) as masked
array math; :class:`Stabilizer` is its batch of one, for a single robot's controller.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.control.stabilizer_batch import (
    BatchStabilizer,
    BatchStabilizerOutput,
    BatchStabilizerState,
)
from lipgym.control.stabilizer_config import StabilizerConfig
from lipgym.control.support import clip_to_support

__all__ = [
    "BatchStabilizer",
    "BatchStabilizerOutput",
    "BatchStabilizerState",
    "Stabilizer",
    "StabilizerConfig",
    "StabilizerOutput",
    "StabilizerState",
    "clip_to_support",
]


@dataclass
class StabilizerState:
    """One robot's integrator states of the stabilizer (reset at the start of an episode)."""

    ankle: NDArray[np.float64]  # (2, 2): per foot, (pitch, roll) admittance angles (rad)
    dz: float = 0.0  # foot height difference, left minus right (m)
    com_offset: NDArray[np.float64] | None = None  # (2,) CoM target offset (m)

    @classmethod
    def zero(cls) -> StabilizerState:
        return cls(ankle=np.zeros((2, 2)), dz=0.0, com_offset=np.zeros(2))


@dataclass
class StabilizerOutput:
    """One robot's tick: corrections and internal references (world frame, SI units)."""

    zmp_desired: NDArray[np.float64]  # (2,) after DCM feedback and clipping
    cop_desired: NDArray[np.float64]  # (2, 2) per foot
    force_ratio: float  # left foot's share of the vertical load
    com_offset: NDArray[np.float64]  # (2,)
    foot_dz: NDArray[np.float64]  # (2,) foot height offsets (m)
    ankle_offsets: NDArray[np.float64]  # (2, 2) (pitch, roll) per foot (rad)
    hip_offsets: NDArray[np.float64]  # (2, 2) (pitch, roll) per foot's hip (rad)


class Stabilizer:
    """One robot's stabilizer: a :class:`BatchStabilizer` of one robot.

    Args:
        config: gains.
        sole_half_size: (2,) sole half length and width (m).
        dt: tick period (s).
    """

    def __init__(
        self, config: StabilizerConfig, sole_half_size: NDArray[np.float64], dt: float
    ) -> None:
        self.batch = BatchStabilizer(config, sole_half_size, dt, 1)
        self.config = config
        self.half_size = self.batch.half_size
        self.dt = self.batch.dt

    @property
    def state(self) -> StabilizerState:
        """The integrator states: ``ankle`` and ``com_offset`` views of the batch's, ``dz`` a
        copy (assign a :class:`StabilizerState` to set them)."""
        st = self.batch.state
        return StabilizerState(ankle=st.ankle[0], dz=float(st.dz[0]), com_offset=st.com_offset[0])

    @state.setter
    def state(self, value: StabilizerState) -> None:
        st = self.batch.state
        st.ankle[0] = value.ankle
        st.dz[0] = value.dz
        st.com_offset[0] = 0.0 if value.com_offset is None else value.com_offset

    def reset(self) -> None:
        """Zero the integrator states."""
        self.batch.reset()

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
        """One tick: :meth:`BatchStabilizer.step`'s arguments without the leading N.

        ``sole_centres`` (2, 3) measured sole centres, ``foot_fz`` (2,), ``foot_force`` (2, 3) and
        ``foot_torque`` (2, 3) the measured contact wrench of each foot about its sole centre,
        the pelvis tilt (roll, pitch) (rad, rad/s); the rest world-frame (2,) or (3,).
        """
        out = self.batch.step(
            omega=omega,
            zmp_ref=np.asarray(zmp_ref)[None],
            dcm_ref=np.asarray(dcm_ref)[None],
            com=np.asarray(com)[None],
            com_vel=np.asarray(com_vel)[None],
            contact_plan=np.asarray(contact_plan)[None],
            sole_centres=np.asarray(sole_centres)[None],
            foot_yaws=np.asarray(foot_yaws)[None],
            foot_fz=np.asarray(foot_fz)[None],
            foot_force=np.asarray(foot_force)[None],
            foot_torque=np.asarray(foot_torque)[None],
            zmp_measured=np.asarray(zmp_measured)[None],
            pelvis_tilt=np.asarray(pelvis_tilt)[None],
            pelvis_tilt_rate=np.asarray(pelvis_tilt_rate)[None],
        )
        return StabilizerOutput(
            zmp_desired=out.zmp_desired[0],
            cop_desired=out.cop_desired[0],
            force_ratio=float(out.force_ratio[0]),
            com_offset=out.com_offset[0],
            foot_dz=out.foot_dz[0],
            ankle_offsets=out.ankle_offsets[0],
            hip_offsets=out.hip_offsets[0],
        )
