"""Reward terms of the walking environments: tracking the plan, the command, posture, effort.

Each term is computed unweighted, then multiplied by its weight of :class:`RewardWeights`;
``info["reward_terms"]`` holds the weighted terms and the reward is their sum.

- ``com_tracking``: ``exp(−(|c − c_ref| / s_com)²)``, horizontal CoM against the bounded plan.
- ``dcm_tracking``: ``exp(−(|ξ − ξ_ref| / s_dcm)²)``, divergent component (eq. 20) against the plan.
- ``zmp_tracking``: ``exp(−(|p − p_ref| / s_zmp)²)``, measured ZMP against the reference (0 when
  no foot is loaded).
- ``foot_placement``: mean over the feet the plan has in contact of
  ``exp(−(|f − f_ref| / s_foot)²)``, sole centres in the plane.
- ``velocity_tracking``: ``exp(−(|v̄ − v_cmd| / s_v)²)`` with ``v̄`` the CoM velocity averaged over
  the last stride (heading frame) and the yaw rate of the pelvis against the command.
- ``upright``: ``exp(−(tilt / s_tilt)²)``, pelvis roll and pitch (rad).
- ``alive``: 1 per step.
- ``action_magnitude``: ``−mean(a²)``; ``action_rate``: ``−mean((a − a_prev)²)``.
- ``torque``: ``−mean((τ / τ_max)²)`` over the leg joints.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from lipgym.envs.config import RewardWeights

__all__ = ["TERMS", "reward_terms"]

TERMS = (
    "com_tracking",
    "dcm_tracking",
    "zmp_tracking",
    "foot_placement",
    "velocity_tracking",
    "upright",
    "alive",
    "action_magnitude",
    "action_rate",
    "torque",
)


def _track(err: float, scale: float) -> float:
    return math.exp(-((err / scale) ** 2))


def _mean_square(v: NDArray[np.float64]) -> float:
    return float(np.dot(v, v)) / v.size


def reward_terms(
    w: RewardWeights,
    *,
    com_err: float,
    dcm_err: float,
    zmp_err: float | None,
    foot_errs: list[float],
    vel_err: float,
    tilt: float,
    action: NDArray[np.float64],
    prev_action: NDArray[np.float64],
    torque_ratio: NDArray[np.float64],
) -> dict[str, float]:
    """Weighted reward terms (see the module docstring); errors are norms in SI units."""
    da = action - prev_action
    return {
        "com_tracking": w.com_tracking * _track(com_err, w.com_scale),
        "dcm_tracking": w.dcm_tracking * _track(dcm_err, w.dcm_scale),
        "zmp_tracking": 0.0 if zmp_err is None else w.zmp_tracking * _track(zmp_err, w.zmp_scale),
        "foot_placement": w.foot_placement
        * (sum(_track(e, w.foot_scale) for e in foot_errs) / len(foot_errs) if foot_errs else 0.0),
        "velocity_tracking": w.velocity_tracking * _track(vel_err, w.velocity_scale),
        "upright": w.upright * _track(tilt, w.upright_scale),
        "alive": w.alive,
        "action_magnitude": -w.action_magnitude * _mean_square(action),
        "action_rate": -w.action_rate * _mean_square(da),
        "torque": -w.torque * _mean_square(torque_ratio),
    }
