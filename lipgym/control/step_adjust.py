"""Online step adjustment from the boundedness constraint (eq. 16/23).

At a touchdown at time ``t`` the measured divergent component ``ξ = x_c + ẋ_c/ω`` (eq. 20) generally
differs from the plan's. Keeping everything else, moving the next footstep (and every later one
with it) by ``δ`` adds ``δ·U(t)`` to the ZMP, with ``U`` the held unit step of that footstep's
double support. The plan is bounded from the measured state iff (eq. 23)

    ξ_measured = x_u*(t; z_plan) + δ · x_u*(t; U)    ⇔    δ = (ξ_measured − ξ_plan) / x_u*(t; U),

the paper's "the ZMP is to be determined so that (16) is satisfied for the current initial
conditions". ``x_u*(t; U) ≈ e^{−ω (t_land − t)}`` is small (the next footstep acts late), so the
shift is a dead-banded, gain-scaled, clipped version of ``δ``; the plan is then rebuilt from the
measured state, what the clip left over going into a fading ZMP offset (:mod:`lipgym.gait.plan`).
Shifts are limited in the heading frame of the moved footstep.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.gait import GaitConfig, GaitPlanner
from lipgym.lip import BoundedCoM, basis_step

__all__ = ["StepAdjustConfig", "StepAdjuster"]


@dataclass(frozen=True)
class StepAdjustConfig:
    """Online step adjustment settings.

    Attributes:
        enabled: adjust at touchdown.
        gain: fraction of the boundedness shift ``δ`` applied.
        deadband: DCM errors below this norm are left to the stabilizer (m).
        max_forward, max_backward, max_outward, max_inward: shift limits in the moved
            footstep's heading frame (m); outward is away from the stance foot.
    """

    enabled: bool = False
    gain: float = 1.0
    deadband: float = 0.02
    max_forward: float = 0.15
    max_backward: float = 0.10
    max_outward: float = 0.12
    max_inward: float = 0.04

    def __post_init__(self) -> None:
        for name in (
            "gain",
            "deadband",
            "max_forward",
            "max_backward",
            "max_outward",
            "max_inward",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")


class StepAdjuster:
    """Applies :class:`StepAdjustConfig` to a :class:`GaitPlanner` at touchdown."""

    def __init__(self, config: StepAdjustConfig, gait: GaitConfig) -> None:
        self.config = config
        self.gait = gait
        self.last_shift = np.zeros(2)
        self.n_adjustments = 0

    def shift_for(
        self, planner: GaitPlanner, t: float, com: NDArray[np.float64], com_vel: NDArray[np.float64]
    ) -> tuple[int, NDArray[np.float64]] | None:
        """The placement to move and its (dx, dy) (m), or None when there is nothing to do."""
        cfg, gait = self.config, self.gait
        plan = planner.plan
        om = gait.omega
        ref = plan.reference(t)
        err = com + com_vel / om - ref.dcm
        norm = float(np.hypot(*err))
        if norm <= cfg.deadband:
            return None
        # the next footstep not lifted yet
        idx = next((i for i in range(2, len(plan.placements)) if plan.t_lift[i] > t), None)
        if idx is None or idx >= len(plan.placements) - 1:
            return None  # stopping: leave it to the stabilizer
        t_land = plan.t_land[idx]
        sens = BoundedCoM(basis_step(t_land, gait.double_support, t0=t), om, xs0=0.0).xu0
        delta = cfg.gain * err * (1.0 - cfg.deadband / norm) / sens
        step = plan.placements[idx]
        c, s = math.cos(step.yaw), math.sin(step.yaw)
        fwd, lat = c * delta[0] + s * delta[1], -s * delta[0] + c * delta[1]
        fwd = min(max(fwd, -cfg.max_backward), cfg.max_forward)
        out_sign = 1.0 if step.side == 0 else -1.0  # left foot: outward is +y in its frame
        lat_out = min(max(out_sign * lat, -cfg.max_inward), cfg.max_outward)
        lat = out_sign * lat_out
        return idx, np.array([c * fwd - s * lat, s * fwd + c * lat])

    def adjust(
        self, planner: GaitPlanner, t: float, com: NDArray[np.float64], com_vel: NDArray[np.float64]
    ) -> bool:
        """Shift the next footstep and rebuild the plan from the measured state; True if done."""
        found = self.shift_for(planner, t, np.asarray(com)[:2], np.asarray(com_vel)[:2])
        if found is None:
            self.last_shift = np.zeros(2)
            return False
        idx, shift = found
        planner.shift_footstep(idx, float(shift[0]), float(shift[1]), t)
        planner.replan(t, com, com_vel)
        self.last_shift = shift
        self.n_adjustments += 1
        return True
