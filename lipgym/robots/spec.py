"""Robot description for the walking stack: names, nominal pose, gains, limits (no MuJoCo here).

Conventions: SI units (m, rad, N·m, N·m·s/rad); world z up, x forward; a foot body's frame is the
MuJoCo body frame of the foot link (for the G1 the ankle-roll link, axis-aligned with the world when
the foot is flat). Per-leg tuples are ordered (left, right); per-joint tuples follow the kinematic
order of ``leg_joints`` (hip pitch, hip roll, hip yaw, knee, ankle pitch, ankle roll for the G1).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["LEGS", "RobotSpec", "SoleFrame", "sole_frame_from_spheres"]

LEGS: tuple[str, str] = ("left", "right")


@dataclass(frozen=True, eq=False)
class SoleFrame:
    """The sole of one foot, in that foot body's frame (m).

    Attributes:
        centre: (3,) centre of the sole rectangle, on the sole plane (the contact points' plane).
        half_size: (2,) half length along the foot x axis and half width along its y axis of the
            rectangle bounding the contact points.
        points: (n, 3) contact points (bottom of each contact sphere), on the sole plane.
    """

    centre: NDArray[np.float64]
    half_size: NDArray[np.float64]
    points: NDArray[np.float64]

    @property
    def size(self) -> NDArray[np.float64]:
        """(2,) full length and width of the sole rectangle (m)."""
        return 2.0 * self.half_size

    def to_world(self, foot_pos: ArrayLike, foot_mat: ArrayLike) -> NDArray[np.float64]:
        """Sole centre in the world from the foot pose ``xpos`` (3,), ``xmat`` (9,) or (3, 3)."""
        rot = np.asarray(foot_mat, dtype=float).reshape(3, 3)
        return np.asarray(foot_pos, dtype=float) + rot @ self.centre

    def points_world(self, foot_pos: ArrayLike, foot_mat: ArrayLike) -> NDArray[np.float64]:
        """(n, 3) contact points in the world given the foot body pose."""
        rot = np.asarray(foot_mat, dtype=float).reshape(3, 3)
        return np.asarray(foot_pos, dtype=float) + self.points @ rot.T


def sole_frame_from_spheres(positions: ArrayLike, radii: ArrayLike) -> SoleFrame:
    """Build the sole from contact spheres given in the foot body frame.

    Each sphere touches a flat floor at its lowest point, ``pos - r·z``: those points are the sole's
    contact points; the sole plane is at their (common) height, the rectangle bounds them in x/y.

    Args:
        positions: (n, 3) sphere centres in the foot body frame (m), n ≥ 3.
        radii: (n,) or scalar sphere radii (m).
    """
    pos = np.atleast_2d(np.asarray(positions, dtype=float))
    rad = np.broadcast_to(np.asarray(radii, dtype=float), (pos.shape[0],))
    if pos.shape[0] < 3 or pos.shape[1] != 3:
        raise ValueError(f"need at least 3 contact spheres as (n, 3) positions, got {pos.shape}")
    points = pos.copy()
    points[:, 2] -= rad
    if np.ptp(points[:, 2]) > 1e-6:
        raise ValueError("contact spheres do not share one sole plane (bottoms differ in z)")
    lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
    centre = np.array([*(0.5 * (lo + hi)), points[:, 2].mean()])
    points[:, 2] = centre[2]
    return SoleFrame(centre=centre, half_size=0.5 * (hi - lo), points=points)


def _as_tuple(values: Sequence[float]) -> tuple[float, ...]:
    return tuple(float(v) for v in values)


@dataclass(frozen=True)
class RobotSpec:
    """What the walking stack needs to know about one humanoid model.

    Attributes:
        name: short robot name.
        mjcf: MJCF path relative to the Menagerie root (a scene with a floor, preferably).
        pelvis_body: name of the floating-base body.
        floor_geom: name of the floor plane geom; added by the loader when the MJCF has none.
        leg_joints: (left, right) joint names, each in kinematic order from the pelvis.
        foot_bodies: (left, right) foot body names (the bodies holding the contact geoms).
        foot_sites: (left, right) site names at the ankle (informational; may be empty strings).
        leg_pitch_indices: indices into a leg's joints of hip pitch, knee, ankle pitch (the joints
            the sagittal crouch solve moves).
        crouch_leg_qpos: (6,) nominal crouch joint angles of one leg (rad); both legs use them
            (the crouch is sagittal, so the left/right mirror is the identity).
        crouch_other_qpos: (name, angle) pairs for non-leg joints in the crouch (rad); joints not
            named are at 0.
        crouch_pelvis_height: pelvis height with the soles on the floor in the crouch (m); the
            loader recomputes it from the kinematics, this is the nominal value.
        com_height: walking CoM height above the floor (m), the LIP height.
        leg_kp: (6,) position gain per leg joint (N·m/rad), written into the leg actuators.
        leg_kd: (6,) damping gain per leg joint (N·m·s/rad), written into the leg actuators'
            velocity gain (``biasprm[2] = −kd``), so it is part of the torque-limited drive PD.
        leg_torque_limits: (6,) symmetric torque limit per leg joint (N·m), cross-checked against
            the model's ``jnt_actfrcrange`` at load.
        sole_size: nominal (length, width) of the sole rectangle (m), cross-checked at load
            against the one derived from the contact geoms.
    """

    name: str
    mjcf: str
    pelvis_body: str
    floor_geom: str
    leg_joints: tuple[tuple[str, ...], tuple[str, ...]]
    foot_bodies: tuple[str, str]
    foot_sites: tuple[str, str]
    leg_pitch_indices: tuple[int, int, int]
    crouch_leg_qpos: tuple[float, ...]
    crouch_other_qpos: tuple[tuple[str, float], ...]
    crouch_pelvis_height: float
    com_height: float
    leg_kp: tuple[float, ...]
    leg_kd: tuple[float, ...]
    leg_torque_limits: tuple[float, ...]
    sole_size: tuple[float, float]

    def __post_init__(self) -> None:
        n = len(self.leg_joints[0])
        if len(self.leg_joints) != 2 or len(self.leg_joints[1]) != n:
            raise ValueError("leg_joints must be (left, right) with the same number of joints")
        for attr in ("crouch_leg_qpos", "leg_kp", "leg_kd", "leg_torque_limits"):
            values = getattr(self, attr)
            if len(values) != n:
                raise ValueError(f"{attr} needs {n} values (one per leg joint), got {len(values)}")
            object.__setattr__(self, attr, _as_tuple(values))
        if any(k <= 0 for k in self.leg_kp) or any(k < 0 for k in self.leg_kd):
            raise ValueError("leg_kp must be > 0 and leg_kd >= 0")
        if any(not 0 <= i < n for i in self.leg_pitch_indices):
            raise ValueError("leg_pitch_indices out of range")

    @property
    def n_leg_joints(self) -> int:
        """Joints per leg."""
        return len(self.leg_joints[0])

    @property
    def all_leg_joints(self) -> tuple[str, ...]:
        """Left then right leg joint names (2·n_leg_joints)."""
        return self.leg_joints[0] + self.leg_joints[1]

    def kp_by_joint(self) -> dict[str, float]:
        """Leg joint name → position gain (N·m/rad)."""
        return {j: kp for leg in self.leg_joints for j, kp in zip(leg, self.leg_kp, strict=True)}

    def kd_by_joint(self) -> dict[str, float]:
        """Leg joint name → joint damping (N·m·s/rad)."""
        return {j: kd for leg in self.leg_joints for j, kd in zip(leg, self.leg_kd, strict=True)}

    def crouch_by_joint(self) -> dict[str, float]:
        """Joint name → nominal crouch angle (rad), legs and the named other joints."""
        out = {
            j: q for leg in self.leg_joints for j, q in zip(leg, self.crouch_leg_qpos, strict=True)
        }
        out.update(dict(self.crouch_other_qpos))
        return out
