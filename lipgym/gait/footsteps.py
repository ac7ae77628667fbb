"""Footsteps from a velocity command: a unicycle path with the feet on either side of it.

The path pose ``(x, y, θ)`` (the point between the feet and the heading) advances once per step by
the command integrated over one step duration (:func:`lipgym.gait.cadence.step_timing`: the
nominal step, shorter for a fast command), in the heading frame, clipped to the step limits.
A lateral command moves the path only on the steps of the leading foot (the foot on the side of
motion steps out by ``2 v_y T``, the other closes in), so the feet never cross. Each foot lands on
its side of the new path pose, ``step_width / 2`` away, with the path heading as its yaw.
Positions are sole centres in the world (m), yaws in rad.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.gait.cadence import step_timing
from lipgym.gait.config import Command, GaitConfig

__all__ = [
    "LEFT",
    "RIGHT",
    "Footstep",
    "PathPose",
    "keep_apart",
    "next_footstep",
    "place",
    "stance_path_pose",
]

LEFT, RIGHT = 0, 1


@dataclass(frozen=True)
class PathPose:
    """A point of the walking path between the feet: position (m) and heading (rad)."""

    x: float
    y: float
    heading: float


@dataclass(frozen=True)
class Footstep:
    """Where one foot stands: its sole centre ``(x, y)`` on the ground (m) and yaw (rad).

    ``path`` is the path pose this footstep was placed from (the base of the next step).
    """

    side: int
    x: float
    y: float
    yaw: float
    path: PathPose
    advance: float = 0.0  # forward path advance of the step that placed it (m)
    lateral: float = 0.0  # lateral speed it was placed for (m/s)
    turn: float = 0.0  # turning rate it was placed for (rad/s)

    @property
    def xy(self) -> NDArray[np.float64]:
        return np.array([self.x, self.y])

    @property
    def pose(self) -> NDArray[np.float64]:
        """(x, y, yaw)."""
        return np.array([self.x, self.y, self.yaw])

    def shifted(self, dx: float, dy: float) -> Footstep:
        """The same footstep moved by ``(dx, dy)`` in the world (m); the path moves with it."""
        p = self.path
        return Footstep(
            self.side,
            self.x + dx,
            self.y + dy,
            self.yaw,
            PathPose(p.x + dx, p.y + dy, p.heading),
            self.advance,
            self.lateral,
            self.turn,
        )


def _side_sign(side: int) -> float:
    return 1.0 if side == LEFT else -1.0


def place(
    path: PathPose,
    side: int,
    config: GaitConfig,
    advance: float = 0.0,
    lateral: float = 0.0,
    turn: float = 0.0,
) -> Footstep:
    """The footstep of ``side`` beside the path pose (placed for ``lateral`` m/s and ``turn``
    rad/s)."""
    c, s = math.cos(path.heading), math.sin(path.heading)
    off = _side_sign(side) * 0.5 * config.step_width
    return Footstep(
        side, path.x - s * off, path.y + c * off, path.heading, path, advance, lateral, turn
    )


def _toward(previous: float, target: float, limit: float) -> float:
    """``target``, or ``previous`` moved toward it by ``limit`` at most (0: no limit)."""
    if limit <= 0.0:
        return target
    return min(max(target, previous - limit), previous + limit)


def stance_path_pose(left: Footstep | NDArray, right: Footstep | NDArray) -> PathPose:
    """The path pose between two footsteps (or two (x, y, yaw) arrays): midpoint, mean yaw."""
    lp = left.pose if isinstance(left, Footstep) else np.asarray(left, dtype=float)
    rp = right.pose if isinstance(right, Footstep) else np.asarray(right, dtype=float)
    heading = math.atan2(math.sin(lp[2]) + math.sin(rp[2]), math.cos(lp[2]) + math.cos(rp[2]))
    return PathPose(0.5 * (lp[0] + rp[0]), 0.5 * (lp[1] + rp[1]), heading)


def next_footstep(previous: Footstep, command: Command | None, config: GaitConfig) -> Footstep:
    """The footstep after ``previous`` (of the other side) for ``command``; ``None`` = stop.

    A stop places the foot beside the previous one (same path pose): the feet end side by side.
    """
    side = 1 - previous.side
    path = previous.path
    if command is None:
        return place(path, side, config)
    T = step_timing(command, config).duration  # the nominal step, or shorter (cadence.py)
    vy = _toward(previous.lateral, command.vy, config.max_lateral_change)
    turn = _toward(previous.turn, command.yaw_rate, config.max_turn_change)
    dtheta = float(np.clip(turn * T, -config.max_step_yaw, config.max_step_yaw))
    dx = float(np.clip(command.vx * T, -config.max_step_backward, config.max_step_forward))
    # accelerate and decelerate gradually: the forward advance changes by at most
    # max_step_change per step (a start from standing ramps up over a few steps)
    dx = _toward(previous.advance, dx, config.max_step_change)
    # lateral: only the foot on the side of motion steps out (2 v_y T); the other closes in.
    leading = (vy > 0 and side == LEFT) or (vy < 0 and side == RIGHT)
    dy = 2.0 * vy * T if leading else 0.0
    dy = float(np.clip(dy, -config.max_step_lateral, config.max_step_lateral))
    mid = path.heading + 0.5 * dtheta
    c, s = math.cos(mid), math.sin(mid)
    new_path = PathPose(path.x + c * dx - s * dy, path.y + s * dx + c * dy, path.heading + dtheta)
    return keep_apart(place(new_path, side, config, dx, vy, turn), previous, config)


def keep_apart(step: Footstep, stance: Footstep, config: GaitConfig) -> Footstep:
    """Push ``step`` out sideways so it is at least ``min_foot_separation`` from ``stance``."""
    c, s = math.cos(stance.yaw), math.sin(stance.yaw)
    lateral = -s * (step.x - stance.x) + c * (step.y - stance.y)
    need = _side_sign(step.side) * config.min_foot_separation
    short = need - lateral
    if short * _side_sign(step.side) <= 0.0:
        return step
    return step.shifted(-s * short, c * short)
