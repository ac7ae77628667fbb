"""Whole-body inverse kinematics of one robot: :class:`WholeBodyIK` is a batch of one of
:class:`lipgym.control.ik_batch.BatchWholeBodyIK` (the algorithm is described there).

The IK owns its ``MjData`` (never the simulation's); after a solve ``ik.data`` holds the solution
with kinematics and ``subtree_com``/``cinert`` current and zero velocity (ready for
:class:`lipgym.control.feedforward.StaticFeedforward`).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.control.ik_batch import BatchWholeBodyIK
from lipgym.control.ik_config import BatchIKResult, IKConfig, IKResult, as_shape
from lipgym.robots.model import LoadedRobot

__all__ = ["BatchIKResult", "BatchWholeBodyIK", "IKConfig", "IKResult", "WholeBodyIK"]

_F64 = NDArray[np.float64]


class WholeBodyIK:
    """Whole-body IK for a floating-base biped on its own ``MjData``: a
    :class:`BatchWholeBodyIK` of one robot with single-robot shapes.

    Args:
        robot: the loaded robot (model, leg ids, pelvis, crouch).
        config: solver settings.

    Attributes:
        batch: the underlying :class:`BatchWholeBodyIK` (N = 1).
        data: the IK's ``MjData``; after :meth:`solve` its ``qpos`` is the solution, kinematics and
            CoM quantities current, ``qvel`` zero.
        config: the settings.
    """

    def __init__(self, robot: LoadedRobot, config: IKConfig | None = None) -> None:
        self.batch = BatchWholeBodyIK(robot, 1, config)
        self.robot = robot
        self.config = self.batch.config
        self.model = robot.model
        self.data: mujoco.MjData = self.batch.datas[0]

    @property
    def base_velocity(self) -> _F64:
        """(6,) base part of the last :meth:`velocities` (linear world, angular in the pelvis
        frame, as in ``qvel``)."""
        return self.batch.base_velocity[0]

    def reset(self, qpos: ArrayLike | None = None) -> None:
        """Set the IK configuration (warm start) to ``qpos`` (nq,), default ``robot.crouch_qpos``.

        Non-leg joints (arms, waist) keep these values in every later solve.
        """
        q = None if qpos is None else as_shape("qpos", qpos, (self.model.nq,))[None]
        self.batch.reset(q)

    def task_values(self) -> tuple[_F64, _F64, _F64, _F64]:
        """Current task values (copies): com (3,), pelvis_rot (3, 3), foot_pos (2, 3),
        foot_rot (2, 3, 3), in the world (m, rotation matrices)."""
        com, pelvis, feet, rot = self.batch.task_values()
        return com[0], pelvis[0], feet[0], rot[0]

    def solve(
        self,
        com: ArrayLike,
        pelvis_rot: ArrayLike,
        foot_pos: ArrayLike,
        foot_rot: ArrayLike,
    ) -> IKResult:
        """Solve for the configuration meeting the task targets, warm-started from the last one
        (extrapolated, see :attr:`IKConfig.extrapolate`).

        Args:
            com: (3,) whole-body CoM target (m, world).
            pelvis_rot: (3, 3) pelvis orientation target (world from pelvis).
            foot_pos: (2, 3) left, right foot body origin targets (m, world).
            foot_rot: (2, 3, 3) left, right foot orientation targets (world from foot).

        Returns:
            The solution after at most ``config.max_iters`` DLS steps, with the final errors.
        """
        res = self.batch._solve(
            as_shape("com", com, (3,))[None],
            as_shape("pelvis_rot", pelvis_rot, (3, 3))[None],
            as_shape("foot_pos", foot_pos, (2, 3))[None],
            as_shape("foot_rot", foot_rot, (2, 3, 3))[None],
        )
        return IKResult.from_batch(res, 0)

    def velocities(
        self,
        com_vel: ArrayLike,
        pelvis_angvel: ArrayLike,
        foot_vel: ArrayLike,
        foot_angvel: ArrayLike,
    ) -> _F64:
        """Leg joint velocities (12,) (rad/s) realising the task velocities at the last solution.

        q̇ = Jᵀ (J Jᵀ + λ₀² I)⁻¹ ẋ ≈ J⁻¹ ẋ with the task Jacobian at the solution; the base part is
        kept in :attr:`base_velocity`. Use it as the velocity feed-forward of the joint PD.

        Args:
            com_vel: (3,) CoM velocity (m/s, world).
            pelvis_angvel: (3,) pelvis angular velocity (rad/s, world).
            foot_vel: (2, 3) foot body origin velocities (m/s, world).
            foot_angvel: (2, 3) foot angular velocities (rad/s, world).
        """
        qd = self.batch._velocities(
            as_shape("com_vel", com_vel, (3,))[None],
            as_shape("pelvis_angvel", pelvis_angvel, (3,))[None],
            as_shape("foot_vel", foot_vel, (2, 3))[None],
            as_shape("foot_angvel", foot_angvel, (2, 3))[None],
        )
        return qd[0]
