"""Gait parameters and the walking command (frozen dataclasses, overridable from a CLI)."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from lipgym.errors import ConfigError

__all__ = ["Command", "GaitConfig"]


def _check(name: str, value: float, lo: float, hi: float, *, lo_open: bool = False) -> None:
    ok = math.isfinite(value) and (value > lo if lo_open else value >= lo) and value <= hi
    if not ok:
        bracket = "(" if lo_open else "["
        raise ConfigError(f"{name} must be in {bracket}{lo}, {hi}], got {value}")


@dataclass(frozen=True)
class Command:
    """Walking velocity command in the robot's heading frame.

    Attributes:
        vx: forward speed (m/s).
        vy: lateral speed, positive to the left (m/s).
        yaw_rate: turning rate, positive counter-clockwise seen from above (rad/s).
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            v = float(getattr(self, f.name))
            if not math.isfinite(v):
                raise ConfigError(f"{f.name} must be finite, got {v}")
            object.__setattr__(self, f.name, v)


@dataclass(frozen=True)
class GaitConfig:
    """Timing, geometry and limits of the walking pattern.

    Attributes:
        com_height: LIP height (m), ω = sqrt(g / com_height).
        single_support: single-support duration (s).
        double_support: double-support duration (s), the ZMP transfer between the feet.
        start_duration: the first double support from standing (s): the ZMP moves from between
            the feet onto the first stance foot.
        stop_duration: the last transfer back between the feet (s).
        step_width: lateral distance between the two sole centres (m).
        swing_height: swing-foot apex height above the ground (m).
        touchdown_depth: the swing target this far below the ground (m): firm touchdowns.
        max_step_forward: longest forward step (m), per step relative to the path.
        max_step_backward: longest backward step (m).
        max_step_lateral: largest lateral displacement of the path per step (m).
        max_step_yaw: largest heading change per step (rad).
        max_step_change: largest change of the forward step from one step to the next (m).
        max_lateral_change, max_turn_change: largest change from one step to the next of the
            lateral speed (m/s) and of the turning rate (rad/s) a footstep is placed for, so
            a new command reaches them over a few steps; 0: at once.
        min_foot_separation: the feet never come closer than this laterally (m).
        zmp_offset_x: ZMP reference ahead of the sole centre, in the foot frame (m).
        keep_out_length, keep_out_width: a swing passes no closer to the stance foot than
            this, ahead or behind (m), unless at least ``keep_out_width`` out on its own side
            (m): a path through that band goes by its corner (:func:`~lipgym.gait.swing.
            keep_out_via`), so a landing close in front of, behind or across the stance foot
            is reached around the stance leg. ``keep_out_length`` 0: straight swings.
        correction_hold: a replan's ZMP offset (the boundedness correction, eq. 16–18) fades
            over the first transfer that starts at least this long after the replan (s); 0:
            over the transfer in progress or the next. A landing that comes sooner then
            carries the offset on to the next sole, which keeps its leverage on the DCM.
        swing_zmp_gain: the swinging leg's ZMP term per unit of swing-foot acceleration (s²,
            :mod:`lipgym.gait.swing_zmp`): the CoM plan is the bounded solution for the ZMP
            reference minus this times the planned swing-foot acceleration, so the multibody
            ZMP stays on the reference (eq. 19). 0: the plain LIP plan.
        cadence_speed: forward speed (m/s) above which the steps shorten as
            ``sqrt(cadence_speed / |v_x|)``, and below which a command a per-step limit would
            clip gets shorter steps instead, down to ``min_step_duration``
            (:mod:`lipgym.gait.cadence`); 0: the nominal timing for every command.
        min_step_duration: shortest step (s) the schedule plans.
        max_swing_speed: fastest mean horizontal swing-foot speed (m/s) a step may need.
        fast_speed: forward speed (m/s) above which a command walks the **fast gait**
            (:func:`~lipgym.gait.cadence.is_fast`): swings ``fast_swing_height`` high, and the
            stabilizer's ``fast_attitude_gain`` (:class:`~lipgym.control.stabilizer.
            StabilizerConfig`); 0: no fast gait.
        fast_swing_height: swing-foot apex height (m) of the fast gait's steps.
        transfer: ``"cubic"`` or ``"quintic"`` ZMP transfer polynomial in double support.
        horizon_steps: footsteps planned ahead of the current one (the plan ends with a stop).
        g: gravity (m/s²).
    """

    com_height: float = 0.62
    single_support: float = 0.6
    double_support: float = 0.2
    start_duration: float = 0.8
    stop_duration: float = 0.4
    step_width: float = 0.20
    swing_height: float = 0.04
    touchdown_depth: float = 0.0
    max_step_forward: float = 0.35
    max_step_backward: float = 0.15
    max_step_lateral: float = 0.12
    max_step_yaw: float = 0.35
    max_step_change: float = 0.1
    max_lateral_change: float = 0.0
    max_turn_change: float = 0.0
    min_foot_separation: float = 0.14
    zmp_offset_x: float = 0.0
    keep_out_length: float = 0.0
    keep_out_width: float = 0.11
    correction_hold: float = 0.0
    swing_zmp_gain: float = 0.0
    cadence_speed: float = 0.0
    min_step_duration: float = 0.3
    max_swing_speed: float = 2.5
    fast_speed: float = 0.0
    fast_swing_height: float = 0.04
    transfer: str = "quintic"
    horizon_steps: int = 8
    g: float = 9.81

    def __post_init__(self) -> None:
        _check("com_height", self.com_height, 0.0, 5.0, lo_open=True)
        _check("single_support", self.single_support, 0.05, 5.0)
        _check("double_support", self.double_support, 0.01, 5.0)
        _check("start_duration", self.start_duration, 0.05, 10.0)
        _check("stop_duration", self.stop_duration, 0.05, 10.0)
        _check("step_width", self.step_width, 0.0, 1.0, lo_open=True)
        _check("swing_height", self.swing_height, 0.0, 0.5)
        _check("touchdown_depth", self.touchdown_depth, 0.0, 0.05)
        _check("max_step_forward", self.max_step_forward, 0.0, 2.0)
        _check("max_step_backward", self.max_step_backward, 0.0, 2.0)
        _check("max_step_lateral", self.max_step_lateral, 0.0, 1.0)
        _check("max_step_yaw", self.max_step_yaw, 0.0, math.pi / 2)
        _check("max_step_change", self.max_step_change, 0.01, 2.0)
        _check("max_lateral_change", self.max_lateral_change, 0.0, 2.0)
        _check("max_turn_change", self.max_turn_change, 0.0, 5.0)
        _check("min_foot_separation", self.min_foot_separation, 0.0, self.step_width)
        _check("zmp_offset_x", self.zmp_offset_x, -0.2, 0.2)
        _check("keep_out_length", self.keep_out_length, 0.0, 0.5)
        _check("keep_out_width", self.keep_out_width, 0.0, self.step_width)
        _check("correction_hold", self.correction_hold, 0.0, 5.0)
        _check("swing_zmp_gain", self.swing_zmp_gain, 0.0, 0.05)
        _check("cadence_speed", self.cadence_speed, 0.0, 5.0)
        _check("fast_speed", self.fast_speed, 0.0, 5.0)
        _check("fast_swing_height", self.fast_swing_height, 0.0, 0.5)
        if self.cadence_speed > 0.0:
            ds = self.double_support
            _check("min_step_duration", self.min_step_duration, ds, 5.0, lo_open=True)
        _check("max_swing_speed", self.max_swing_speed, 0.0, 20.0, lo_open=True)
        _check("horizon_steps", self.horizon_steps, 2, 100)
        _check("g", self.g, 0.0, 100.0, lo_open=True)
        if self.transfer not in ("cubic", "quintic"):
            raise ConfigError(f"transfer must be 'cubic' or 'quintic', got {self.transfer!r}")

    @property
    def omega(self) -> float:
        """LIP natural frequency (1/s)."""
        return math.sqrt(self.g / self.com_height)

    @property
    def step_duration(self) -> float:
        """One step: single plus double support (s)."""
        return self.single_support + self.double_support

    def lift_off(self, step: int) -> float:
        """Planned lift-off (plan time, s) of step ``step`` (1: the first swing) of a walk from
        standing, before any re-timing."""
        return self.start_duration + (step - 1) * self.step_duration
