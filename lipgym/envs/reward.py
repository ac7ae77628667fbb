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


def _track(err: NDArray[np.float64], scale: float) -> NDArray[np.float64]:
    return np.exp(-((err / scale) ** 2))


def _mean_squares(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """(K,) mean of the squares of each row of ``v`` (K, M) (one ``np.dot`` per row: the same
    bits for a row in any batch)."""
    return np.array([float(np.dot(row, row)) for row in v]) / v.shape[1]


def reward_terms(
    w: RewardWeights,
    *,
    com_err: NDArray[np.float64],
    dcm_err: NDArray[np.float64],
    zmp_err: NDArray[np.float64],
    foot_errs: NDArray[np.float64],
    vel_err: NDArray[np.float64],
    tilt: NDArray[np.float64],
    action: NDArray[np.float64],
    prev_action: NDArray[np.float64],
    torque_ratio: NDArray[np.float64],
) -> dict[str, NDArray[np.float64]]:
    """Weighted reward terms (see the module docstring) of K robots, each a (K,) array.

    The errors are norms in SI units, each (K,): ``zmp_err`` NaN where no foot is loaded,
    ``foot_errs`` (K, 2) NaN for a foot the plan has in the air; ``action``, ``prev_action``
    (K, A), ``torque_ratio`` (K, 12).
    """
    k = len(com_err)
    planted = np.isfinite(foot_errs)
    feet = np.where(planted, _track(np.where(planted, foot_errs, 0.0), w.foot_scale), 0.0)
    n_feet = planted.sum(axis=1)
    foot = np.divide(feet.sum(axis=1), n_feet, out=np.zeros(k), where=n_feet > 0)
    seen = np.isfinite(zmp_err)
    zmp = w.zmp_tracking * _track(np.where(seen, zmp_err, 0.0), w.zmp_scale)
    return {
        "com_tracking": w.com_tracking * _track(com_err, w.com_scale),
        "dcm_tracking": w.dcm_tracking * _track(dcm_err, w.dcm_scale),
        "zmp_tracking": np.where(seen, zmp, 0.0),
        "foot_placement": w.foot_placement * foot,
        "velocity_tracking": w.velocity_tracking * _track(vel_err, w.velocity_scale),
        "upright": w.upright * _track(tilt, w.upright_scale),
        "alive": np.full(k, w.alive),
        "action_magnitude": -w.action_magnitude * _mean_squares(action),
        "action_rate": -w.action_rate * _mean_squares(action - prev_action),
        "torque": -w.torque * _mean_squares(torque_ratio),
    }
