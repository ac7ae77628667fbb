"""The observation layout: a flat float32 vector, every block named (names ↔ slices).

Frames: "base" is the pelvis frame; "heading" is the world frame rotated by the pelvis yaw (z up,
x forward along the heading). Plan quantities are errors against the analytical plan.

| block | size | content |
|---|---|---|
| ``gravity`` | 3 | gravity direction in the base frame (unit vector) |
| ``base_ang_vel`` | 3 | pelvis angular velocity, base frame (rad/s) |
| ``base_lin_vel`` | 3 | pelvis linear velocity, base frame (m/s) |
| ``joint_pos`` | 12 | leg joint angles minus the nominal crouch (rad) |
| ``joint_vel`` | 12 | leg joint velocities (rad/s) |
| ``last_action`` | A | the previous action (12 for ``joint``, 4 for ``plan``) |
| ``phase`` | 2 | sin, cos of the stride phase (one stride = left + right step) |
| ``contact_plan`` | 2 | planned contact of the left, right foot (0/1) |
| ``command`` | 3 | vx, vy (m/s), yaw rate (rad/s) |
| ``com_error`` | 4 | CoM − plan: position (2, m), velocity (2, m/s), heading frame |
| ``dcm_error`` | 2 | DCM − plan DCM (m), heading frame |
| ``zmp_preview`` | 6 | ZMP reference now, +0.2 s, +0.4 s, relative to the CoM (m), heading frame |
| ``next_footsteps`` | 6 | next two footsteps relative to the pelvis: x, y (m), yaw (rad) |
| ``zmp_error`` | 2 | measured ZMP − reference (m), heading frame (0 when unloaded) |

Every entry is clipped to its block's ``BOUNDS`` (the observation space's finite limits): far
beyond anything a walk that has not terminated produces, so clipping never acts on a live walk.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BOUNDS", "NOISE_SCALE", "ObservationLayout"]

#: Per-block standard deviation of the observation noise at ``obs_noise = 1``.
NOISE_SCALE = {
    "gravity": 0.02,
    "base_ang_vel": 0.1,
    "base_lin_vel": 0.05,
    "joint_pos": 0.01,
    "joint_vel": 0.3,
    "com_error": 0.005,
    "dcm_error": 0.005,
    "zmp_error": 0.01,
}

#: Per-block bound ``b``: the block's entries lie in ``[−b, b]`` (observation space limits).
BOUNDS = {
    "gravity": 1.0,
    "base_ang_vel": 100.0,
    "base_lin_vel": 50.0,
    "joint_pos": 10.0,
    "joint_vel": 200.0,
    "last_action": 1.0,
    "phase": 1.0,
    "contact_plan": 1.0,
    "command": 5.0,
    "com_error": 50.0,
    "dcm_error": 50.0,
    "zmp_preview": 50.0,
    "next_footsteps": 50.0,
    "zmp_error": 50.0,
}


@dataclass(frozen=True)
class ObservationLayout:
    """Names and slices of the observation blocks, in order."""

    blocks: tuple[tuple[str, int], ...]

    @classmethod
    def for_action(cls, action_size: int) -> ObservationLayout:
        return cls(
            (
                ("gravity", 3),
                ("base_ang_vel", 3),
                ("base_lin_vel", 3),
                ("joint_pos", 12),
                ("joint_vel", 12),
                ("last_action", action_size),
                ("phase", 2),
                ("contact_plan", 2),
                ("command", 3),
                ("com_error", 4),
                ("dcm_error", 2),
                ("zmp_preview", 6),
                ("next_footsteps", 6),
                ("zmp_error", 2),
            )
        )

    @property
    def size(self) -> int:
        return sum(n for _, n in self.blocks)

    @property
    def slices(self) -> dict[str, slice]:
        out, i = {}, 0
        for name, n in self.blocks:
            out[name] = slice(i, i + n)
            i += n
        return out

    def noise_std(self) -> np.ndarray:
        """Per-entry noise standard deviation at ``obs_noise = 1``."""
        std = np.zeros(self.size)
        for name, sl in self.slices.items():
            std[sl] = NOISE_SCALE.get(name, 0.0)
        return std

    def bounds(self) -> np.ndarray:
        """Per-entry bound (the observation space is ``[−bounds, bounds]``)."""
        b = np.zeros(self.size)
        for name, sl in self.slices.items():
            b[sl] = BOUNDS[name]
        return b

    def table(self) -> str:
        """A names ↔ slices table (markdown)."""
        rows = ["| block | slice |", "|---|---|"]
        rows += [f"| {n} | {s.start}:{s.stop} |" for n, s in self.slices.items()]
        return "\n".join(rows)
