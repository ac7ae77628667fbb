"""Settings and results of the whole-body IK (:mod:`lipgym.control.ik_batch`,
:mod:`lipgym.control.ik`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.errors import ConfigError

__all__ = ["BatchIKResult", "IKConfig", "IKResult", "as_shape"]

_F64 = NDArray[np.float64]


def as_shape(name: str, value: ArrayLike, shape: tuple[int, ...]) -> _F64:
    """``value`` as a float array of exactly ``shape``; a ValueError naming ``name`` otherwise."""
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    return a


@dataclass(frozen=True)
class IKConfig:
    """Whole-body IK settings.

    Attributes:
        max_iters: Newton/DLS iterations per solve at most.
        tol: stop when every task error norm is below this (m for positions, rad for rotations).
        damping: constant part λ₀ of the damping (task units, m or rad); small, the task is square
            and well conditioned away from a straight knee.
        error_damping: w of the error-dependent part: λ² = λ₀² + w·‖e‖² (Levenberg–Marquardt as
            in Sugihara 2011), so unreachable targets (straight knee) give bounded, smooth steps
            while the convergence near a solution stays quadratic. The velocities use λ₀ only.
        max_step: cap on ``max |Δq|`` of one iteration (m or rad); larger steps are scaled down.
        clip_limits: clip the leg joints to their ``jnt_range`` after every iteration.
        extrapolate: start each solve from the previous solution plus the previous solve's change
            (a secant predictor; the targets of a smooth trajectory sampled at a fixed rate then
            need about one DLS step instead of two). Off: start from the previous solution.
            A reset clears the history.
    """

    max_iters: int = 4
    tol: float = 1e-6
    damping: float = 1e-4
    error_damping: float = 0.5
    max_step: float = 0.5
    clip_limits: bool = True
    extrapolate: bool = True

    def __post_init__(self) -> None:
        if (
            min(self.max_iters, self.damping, self.error_damping) < 0
            or min(self.tol, self.max_step) <= 0
        ):
            raise ConfigError(
                "IKConfig needs max_iters, damping, error_damping >= 0 and tol, max_step > 0"
            )


@dataclass(frozen=True, eq=False)
class BatchIKResult:
    """One solve of N robots (arrays are copies).

    Attributes:
        qpos: (N, nq) the solution configurations.
        leg_qpos: (N, 12) leg joint angles, left then right, leg joint order (rad).
        iterations: (N,) DLS steps taken.
        converged: (N,) every final task error norm below ``tol``.
        com_error: (N,) final ‖CoM error‖ (m).
        pelvis_error: (N,) final pelvis orientation error angle (rad).
        foot_pos_error: (N, 2) final left, right foot position error norms (m).
        foot_rot_error: (N, 2) final left, right foot orientation error angles (rad).
        clipped: (N,) number of leg joints at a clipped joint limit after the last step.
    """

    qpos: _F64
    leg_qpos: _F64
    iterations: NDArray[np.int64]
    converged: NDArray[np.bool_]
    com_error: _F64
    pelvis_error: _F64
    foot_pos_error: _F64
    foot_rot_error: _F64
    clipped: NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class IKResult:
    """One single-robot solve (arrays are copies).

    Attributes:
        qpos: (nq,) the solution configuration.
        leg_qpos: (12,) leg joint angles, left then right, leg joint order (rad).
        iterations: DLS steps taken.
        converged: every final task error norm below ``tol``.
        com_error: final ‖CoM error‖ (m).
        pelvis_error: final pelvis orientation error angle (rad).
        foot_pos_error: (2,) final foot position error norms (m).
        foot_rot_error: (2,) final foot orientation error angles (rad).
        clipped: number of leg joints that were at a clipped joint limit after the last step.
    """

    qpos: _F64
    leg_qpos: _F64
    iterations: int
    converged: bool
    com_error: float
    pelvis_error: float
    foot_pos_error: _F64
    foot_rot_error: _F64
    clipped: int

    @classmethod
    def from_batch(cls, res: BatchIKResult, i: int) -> IKResult:
        """Robot ``i`` of a batched result."""
        return cls(
            qpos=res.qpos[i],
            leg_qpos=res.leg_qpos[i],
            iterations=int(res.iterations[i]),
            converged=bool(res.converged[i]),
            com_error=float(res.com_error[i]),
            pelvis_error=float(res.pelvis_error[i]),
            foot_pos_error=res.foot_pos_error[i],
            foot_rot_error=res.foot_rot_error[i],
            clipped=int(res.clipped[i]),
        )
