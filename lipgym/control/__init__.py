"""Control layer: measured contacts and CoM, stabilizer, whole-body IK (single and batched),
analytical controller."""

from lipgym.control.controller import AnalyticalController, ControllerConfig, ControlOutput
from lipgym.control.feedforward import BatchStaticFeedforward, StaticFeedforward
from lipgym.control.ik import BatchIKResult, BatchWholeBodyIK, IKConfig, IKResult, WholeBodyIK
from lipgym.control.presets import (
    CLASSIC_PRESET,
    CONTROLLER_PRESETS,
    DEFAULT_PRESET,
    controller_preset,
    preset_name,
)
from lipgym.control.recovery import RecoveryConfig, RecoveryStepper
from lipgym.control.sensors import (
    UNLOADED_FZ,
    BatchContactMeasurement,
    ContactMeasurement,
    com_state,
    com_state_batch,
    measure_contacts,
    measure_contacts_batch,
)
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
    "BatchContactMeasurement",
    "BatchIKResult",
    "BatchStabilizer",
    "BatchStabilizerOutput",
    "BatchStaticFeedforward",
    "BatchWholeBodyIK",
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
    "com_state_batch",
    "controller_preset",
    "measure_contacts",
    "measure_contacts_batch",
    "preset_name",
]
