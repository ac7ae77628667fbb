"""Static inverse dynamics for the joint torque feed-forward.

At a configuration q with zero velocity and acceleration, the joint torques that hold the robot
while the floor applies the wrenches (F_i, M_i) at the world points p_i are

    τ = [g(q) − Σ_i (J_p,iᵀ F_i + J_r,iᵀ M_i)]_legs,

with g(q) the generalized gravity force (``mj_rne`` with zero velocity and no acceleration term)
and J_p,i / J_r,i the translational / rotational Jacobians of the foot body at p_i (applied with
``mj_applyFT``, which is ``mj_jac`` followed by Jᵀ[F; M] in C).
The six floating-base rows of the same vector are the wrench imbalance: zero when the given forces
carry the robot's weight and balance the moments about the CoM, so they tell whether a force
distribution is consistent. World frame, SI units (N, N·m, m).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.robots.model import LoadedRobot

__all__ = ["StaticFeedforward"]

_F64 = NDArray[np.float64]


class StaticFeedforward:
    """Leg torque feed-forward τ = [g(q) − Σ Jᵀ F]_legs from desired foot forces.

    Args:
        robot: the loaded robot (model, leg dofs, foot bodies).

    Attributes:
        generalized: (nv,) g(q) − Σ Jᵀ[F; M] of the last call (N, N·m). Rows 0:3 are the free
            joint's linear dofs (world frame), rows 3:6 its angular dofs (pelvis frame): the base
            wrench imbalance, ≈ 0 for a consistent force distribution.
        gravity: (nv,) g(q) of the last call (N, N·m).
    """

    def __init__(self, robot: LoadedRobot) -> None:
        self.robot = robot
        self.model = robot.model
        nv = self.model.nv
        root_jnt = int(self.model.body_jntadr[robot.pelvis_id])
        self._base = int(self.model.jnt_dofadr[root_jnt])
        self._feet = tuple(leg.foot_body_id for leg in robot.legs)
        adr = robot.leg_dof_adr
        contiguous = bool(np.all(np.diff(adr) == 1))
        self._legs = slice(int(adr[0]), int(adr[-1]) + 1) if contiguous else adr
        self._neg_force = np.zeros((2, 3))
        self._neg_moment = np.zeros((2, 3))
        self.generalized = np.zeros(nv)
        self.gravity = np.zeros(nv)

    @property
    def base_residual(self) -> _F64:
        """(6,) floating-base rows of :attr:`generalized`: net force (N, world), moment (N·m,
        pelvis frame) the given forces leave unbalanced."""
        return self.generalized[self._base : self._base + 6]

    def torques(
        self,
        data: mujoco.MjData,
        forces: ArrayLike,
        points: ArrayLike,
        moments: ArrayLike | None = None,
    ) -> _F64:
        """Leg joint torques (12,) (N·m, left then right, leg joint order) holding the pose.

        Args:
            data: an ``MjData`` at the configuration, with ``mj_kinematics`` and ``mj_comPos`` run
                and zero ``qvel``/``cvel`` — e.g. :attr:`WholeBodyIK.data` after a solve (not the
                simulation's data, whose velocities are not zero).
            forces: (2, 3) force the floor applies on the left / right foot (N, world); a zero row
                (swing foot) is skipped.
            points: (2, 3) world points where those forces act (m), e.g. the desired CoPs.
            moments: optional (2, 3) contact torques about ``points`` (N·m, world).

        Returns:
            τ (12,) = [g(q) − Σ Jᵀ F]_legs; :attr:`generalized` holds all nv rows.
        """
        model = self.model
        if data.qvel.any() or data.cvel.any():
            raise ValueError("static inverse dynamics needs data with zero qvel and cvel")
        gen, neg_f, neg_m = self.generalized, self._neg_force, self._neg_moment
        np.negative(forces, out=neg_f)
        p = np.ascontiguousarray(points, dtype=float)
        if moments is None:
            neg_m[:] = 0.0
        else:
            np.negative(moments, out=neg_m)
        mujoco.mj_rne(model, data, 0, gen)  # qvel = 0: gravity only
        self.gravity[:] = gen
        loaded = (
            neg_f.any(axis=1).tolist()
            if moments is None
            else (neg_f.any(axis=1) | neg_m.any(axis=1)).tolist()
        )
        for side, body in enumerate(self._feet):
            if loaded[side]:  # adds Jᵀ(−F) + J_rᵀ(−M) at the point
                mujoco.mj_applyFT(model, data, neg_f[side], neg_m[side], p[side], body, gen)
        return gen[self._legs].copy()
