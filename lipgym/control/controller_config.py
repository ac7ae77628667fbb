"""Everything the analytical controller is made of (:class:`ControllerConfig`), a module of its
own so that the single-robot and the batched controller both import it from below."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from lipgym.control.ik_config import IKConfig
from lipgym.control.recovery_config import RecoveryConfig
from lipgym.control.stabilizer_config import StabilizerConfig
from lipgym.control.step_adjust import StepAdjustConfig
from lipgym.errors import ConfigError
from lipgym.gait import GaitConfig

__all__ = ["ControllerConfig"]


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the analytical controller is made of.

    Attributes:
        gait: gait timing and geometry.
        stabilizer: stabilizer gains.
        ik: whole-body IK settings.
        step_adjust: online step adjustment settings.
        recovery: recovery stepping settings (:mod:`lipgym.control.recovery`).
        control_dt: control period (s); a multiple of the physics time step.
        ik_every: solve the whole-body IK every this many ticks; in between, the joint targets
            are extrapolated with the IK velocities (the stabilizer runs every tick).
        velocity_feedforward: add ``k_d q̇_des`` from the IK task velocities.
        torque_feedforward: add static inverse-dynamics torques on hips and knees.
        stance_yaw_feedback: share (in [0, 1]) of a loaded foot's measured yaw error that the
            whole-body IK takes as that foot's yaw target: the IK otherwise solves the plan's
            poses alone, so a stance foot that slipped in yaw turns the whole robot with it
            and the error stays for good; with 1 the hips turn the pelvis and the next landing
            back onto the plan's heading. 0: the plan's yaws.
    """

    gait: GaitConfig = field(default_factory=GaitConfig)
    stabilizer: StabilizerConfig = field(default_factory=StabilizerConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    step_adjust: StepAdjustConfig = field(default_factory=StepAdjustConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    control_dt: float = 0.01
    ik_every: int = 1
    velocity_feedforward: bool = True
    torque_feedforward: bool = True
    stance_yaw_feedback: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stance_yaw_feedback) and 0 <= self.stance_yaw_feedback <= 1):
            raise ConfigError(
                f"stance_yaw_feedback must be in [0, 1], got {self.stance_yaw_feedback}"
            )
        if not (math.isfinite(self.control_dt) and 0 < self.control_dt <= 0.1):
            raise ConfigError(f"control_dt must be in (0, 0.1] s, got {self.control_dt}")
        if not (isinstance(self.ik_every, int) and 1 <= self.ik_every <= 10):
            raise ConfigError(f"ik_every must be an int in [1, 10], got {self.ik_every}")
