"""Recovery stepping settings (:class:`RecoveryConfig`, a frozen dataclass overridable from a
CLI as ``controller.recovery.<field>=value``); the stepper is :mod:`lipgym.control.recovery`."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lipgym.errors import ConfigError, check_fields

__all__ = ["RecoveryConfig"]


@dataclass(frozen=True)
class RecoveryConfig:
    """Recovery stepping settings (lengths in m in the heading frame of the foot stepped past,
    times in s).

    Attributes:
        enabled: choose the footsteps and their timing online
            (:class:`~lipgym.control.recovery.RecoveryStepper`).
        ankle_x, ankle_y: ZMP offset the stance sole may take before any footstep moves.
        deadband: footstep changes smaller than this are not made.
        reach_forward, reach_backward: farthest landing ahead of / behind the foot stepped past.
        reach_margin: the reach ahead (behind) is at least the commanded step's advance plus
            this (m), so a fast walk keeps room to step further (0: the fixed reach).
        fast_reach_margin: ``reach_margin`` (m) while the command walks the fast gait
            (:func:`lipgym.gait.cadence.is_fast`: faster than ``gait.fast_speed``); None:
            ``reach_margin`` for every command.
        min_width, max_width: lateral distance of a landing from the foot stepped past, on its
            own side (``min_width`` keeps the feet from crossing).
        cross_over: also allow landings closer in than ``min_width`` — down to
            ``cross_width`` — at least ``cross_clearance`` ahead of or behind the foot stepped
            past (the feet in line, or crossed where ``cross_width`` < 0). The swing then goes
            around the stance leg (the gait's ``keep_out_length`` must be set).
        cross_width: least lateral distance of such a landing (m; negative: across the stance
            foot's line).
        cross_clearance: how far ahead of or behind the foot stepped past it must land (m).
        swing_speed: average horizontal speed a re-targeted swing may need to its new target.
        min_swing_left: the swinging foot is not re-targeted later than this before landing.
        min_time_to_land: earliest landing after now that a sooner landing may ask.
        min_single_support: shortest single support a re-timing may leave.
        timing_resolution: grid of the landing times tried.
        retime: allow sooner landings and shorter single supports (else positions only).
        next_step: also shift the footstep after the first free one (two steps of lookahead).
        timing_weight: cost of a landing moved by 1 s, against 1 m of footstep shift (1/s²·m²).
        residual_tolerance: eq. 16 left unmet by at most this at the nominal timing keeps it.
        double_support_trigger: in double support (or a swing about to land), act only where
            the DCM error the sole's band leaves exceeds this (m).
        residual_weight: cost of 1 m of eq. 16 left unsatisfied, against 1 m of footstep shift.
        next_step_weight: cost of 1 m of shift of the second step, against the first's.
        stop_and_stand: where walking on leaves eq. 16 unmet by more than ``stop_residual``,
            also weigh a stop: the swinging foot lands, the other lands beside it and the robot
            stands (the plan's tail of commanded footsteps dropped); the cheaper one is taken.
        stop_residual: the walk-on residual (m) above which a stop is weighed.
        stop_cost: extra cost of a stop (m² of footstep shift), so it is taken only where it
            clearly beats walking on.
    """

    enabled: bool = False
    ankle_x: float = 0.05
    ankle_y: float = 0.02
    deadband: float = 0.01
    reach_forward: float = 0.25
    reach_backward: float = 0.25
    reach_margin: float = 0.0
    fast_reach_margin: float | None = None
    min_width: float = 0.12
    max_width: float = 0.40
    cross_over: bool = False
    cross_width: float = -0.03
    cross_clearance: float = 0.20
    swing_speed: float = 1.5
    min_swing_left: float = 0.10
    min_time_to_land: float = 0.15
    min_single_support: float = 0.3
    timing_resolution: float = 0.04
    retime: bool = True
    next_step: bool = True
    timing_weight: float = 0.5
    residual_tolerance: float = 0.005
    double_support_trigger: float = 0.02
    residual_weight: float = 1000.0
    next_step_weight: float = 1.0
    stop_and_stand: bool = False
    stop_residual: float = 0.02
    stop_cost: float = 0.01

    def __post_init__(self) -> None:
        nonneg = ("ankle_x", "ankle_y", "deadband", "reach_forward", "reach_backward")
        nonneg += ("reach_margin",)
        nonneg += ("min_width", "min_swing_left", "min_time_to_land", "timing_weight")
        nonneg += ("stop_residual", "stop_cost")
        check_fields(
            self, (*nonneg, "residual_tolerance", "double_support_trigger"), False, "recovery."
        )
        check_fields(self, ("fast_reach_margin",), prefix="recovery.", optional=True)
        positive = ("max_width", "swing_speed", "min_single_support", "timing_resolution")
        check_fields(self, (*positive, "residual_weight", "next_step_weight"), True, "recovery.")
        if self.min_width > self.max_width:
            raise ConfigError(
                f"recovery.min_width must be <= max_width ({self.max_width}), got {self.min_width}"
            )
        if not (math.isfinite(self.cross_width) and -0.1 <= self.cross_width <= self.min_width):
            raise ConfigError(
                f"recovery.cross_width must be in [-0.1, min_width ({self.min_width})] m, "
                f"got {self.cross_width}"
            )
        reach = min(self.reach_forward, self.reach_backward)
        if not (math.isfinite(self.cross_clearance) and 0.0 < self.cross_clearance <= reach):
            raise ConfigError(
                "recovery.cross_clearance must be in (0, min(reach_forward, reach_backward)"
                f" ({reach})] m, got {self.cross_clearance}"
            )
