"""Control layer: measured contacts and CoM, stabilizer, whole-body IK, analytical controller."""

from lipgym.control.controller import AnalyticalController, ControllerConfig, ControlOutput
from lipgym.control.feedforward import StaticFeedforward
from lipgym.control.ik import IKConfig, IKResult, WholeBodyIK
from lipgym.control.presets import (
    CLASSIC_PRESET,
    CONTROLLER_PRESETS,
    DEFAULT_PRESET,
    controller_preset,
    preset_name,
)
from lipgym.control.recovery import RecoveryConfig, RecoveryStepper
from lipgym.control.sensors import UNLOADED_FZ, ContactMeasurement, com_state, measure_contacts
from lipgym.control.stabilizer import (
    BatchStabilizer,
    BatchStabilizerOutput,
    Stabilizer,
    StabilizerConfig,
    StabilizerOutput,
)
from lipgym.control.step_adjust import StepAdjustConfig, StepAdjuster

__all__ = [
    "CLASSIC_PRESET",
    "CONTROLLER_PRESETS",
    "DEFAULT_PRESET",
    "UNLOADED_FZ",
    "AnalyticalController",
    "BatchStabilizer",
    "BatchStabilizerOutput",
    "ContactMeasurement",
    "ControlOutput",
    "ControllerConfig",
    "IKConfig",
    "IKResult",
    "RecoveryConfig",
    "RecoveryStepper",
    "Stabilizer",
    "StabilizerConfig",
    "StabilizerOutput",
    "StaticFeedforward",
    "StepAdjustConfig",
    "StepAdjuster",
    "WholeBodyIK",
    "com_state",
    "controller_preset",
    "measure_contacts",
    "preset_name",
]
