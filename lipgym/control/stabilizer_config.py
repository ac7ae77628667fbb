"""The stabilizer's gains and switches (:class:`StabilizerConfig`), a module of its own so that
the single-robot and the batched stabilizer both import it from below."""

from __future__ import annotations

import math
from dataclasses import dataclass

from lipgym.errors import ConfigError, check_fields

__all__ = ["StabilizerConfig"]


@dataclass(frozen=True)
class StabilizerConfig:
    """Gains of the stabilizer (SI units). The defaults walk the G1 (docs/walking.md).

    Attributes:
        dcm_gain: ``k`` of the DCM feedback (1/s).
        support_margin: the desired ZMP stays this far inside the sole edges (m).
        foot_damping: ``D`` (N·m·s/rad) of the ankle admittance.
        foot_damping_leak: ``T`` (s), the admittance angle's return to zero.
        foot_damping_limit: |θ| bound (rad).
        foot_damping_min_load: below this normal force the foot is unloaded (N).
        foot_damping_unloaded_leak: decay time of θ on an unloaded foot (s).
        force_diff_gain: ``K_f`` (m/(N·s)).
        force_diff_leak: ``T_z`` (s).
        force_diff_limit: |Δz| bound (m).
        com_admittance: ``K_c`` (1/s).
        com_admittance_leak: ``T_c`` (s).
        com_admittance_limit: |δ| bound per axis (m).
        attitude_gain: ``k_att`` (rad/rad).
        attitude_damping: ``d_att`` (s).
        fast_attitude_gain: ``k_att`` (rad/rad) of a robot whose command walks the fast gait
            (:func:`lipgym.gait.cadence.is_fast`: faster than ``gait.fast_speed``); None:
            ``attitude_gain`` for every command.
        enabled: master switch (False: pass the plan through untouched).
    """

    dcm_gain: float = 3.0
    support_margin: float = 0.005
    foot_damping: float = 10.0
    foot_damping_leak: float = 1.0
    foot_damping_limit: float = 0.15
    foot_damping_min_load: float = 20.0
    foot_damping_unloaded_leak: float = 0.1
    force_diff_gain: float = 2e-4
    force_diff_leak: float = 1.0
    force_diff_limit: float = 0.03
    com_admittance: float = 1.0
    com_admittance_leak: float = 0.5
    com_admittance_limit: float = 0.05
    attitude_gain: float = 3.0
    attitude_damping: float = 0.1
    fast_attitude_gain: float | None = None
    enabled: bool = True

    def __post_init__(self) -> None:
        for name in (
            "dcm_gain",
            "support_margin",
            "foot_damping_limit",
            "force_diff_gain",
            "force_diff_limit",
            "com_admittance",
            "com_admittance_limit",
            "attitude_gain",
            "attitude_damping",
            "foot_damping_min_load",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ConfigError(f"{name} must be finite and >= 0, got {v}")
        check_fields(self, ("fast_attitude_gain",), optional=True)
        for name in (
            "foot_damping",
            "foot_damping_leak",
            "foot_damping_unloaded_leak",
            "force_diff_leak",
            "com_admittance_leak",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v}")
