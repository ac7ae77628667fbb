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

:class:`BatchStaticFeedforward` does it for N robots (one ``MjData`` each, e.g. the datas of a
:class:`lipgym.control.ik_batch.BatchWholeBodyIK`): the MuJoCo calls run per robot, the rest on
(N, ...) arrays; :class:`StaticFeedforward` is a batch of one with single-robot shapes.
"""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from lipgym.control.ik_config import as_shape
from lipgym.robots.model import LoadedRobot

__all__ = ["BatchStaticFeedforward", "StaticFeedforward"]

_F64 = NDArray[np.float64]


class BatchStaticFeedforward:
    """Leg torque feed-forward τ = [g(q) − Σ Jᵀ F]_legs from desired foot forces, N robots.

    Args:
        robot: the loaded robot (model, leg dofs, foot bodies).
        n: number of robots N (>= 1).

    Attributes:
        generalized: (N, nv) g(q) − Σ Jᵀ[F; M] of the last call (N, N·m). Columns 0:3 are the free
            joint's linear dofs (world frame), 3:6 its angular dofs (pelvis frame): the base
            wrench imbalance, ≈ 0 for a consistent force distribution.
        gravity: (N, nv) g(q) of the last call (N, N·m).
    """

    def __init__(self, robot: LoadedRobot, n: int) -> None:
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive int, got {n!r}")
        self.n = n = int(n)
        self.robot = robot
        self.model = robot.model
        nv = self.model.nv
        root_jnt = int(self.model.body_jntadr[robot.pelvis_id])
        self._base = int(self.model.jnt_dofadr[root_jnt])
        self._feet = tuple(leg.foot_body_id for leg in robot.legs)
        adr = robot.leg_dof_adr
        contiguous = bool(np.all(np.diff(adr) == 1))
        self._legs = slice(int(adr[0]), int(adr[-1]) + 1) if contiguous else adr
        self._neg_force = np.zeros((n, 2, 3))
        self._neg_moment = np.zeros((n, 2, 3))
        self._points = np.zeros((n, 2, 3))
        self.generalized = np.zeros((n, nv))
        self.gravity = np.zeros((n, nv))
        # per robot and side: (−F, −M, p) views (the buffers never move)
        self._wrench_v = [
            tuple(zip(f, m, p, strict=True))
            for f, m, p in zip(self._neg_force, self._neg_moment, self._points, strict=True)
        ]
        self._gen_v = list(self.generalized)

    @property
    def base_residual(self) -> _F64:
        """(N, 6) floating-base columns of :attr:`generalized`: net force (N, world), moment
        (N·m, pelvis frame) the given forces leave unbalanced."""
        return self.generalized[:, self._base : self._base + 6]

    def torques(
        self,
        datas: Sequence[mujoco.MjData],
        forces: ArrayLike,
        points: ArrayLike,
        moments: ArrayLike | None = None,
    ) -> _F64:
        """Leg joint torques (N, 12) (N·m, left then right, leg joint order) holding the poses.

        Args:
            datas: N ``MjData`` at the configurations, with ``mj_kinematics`` and ``mj_comPos``
                run and zero ``qvel``/``cvel`` — e.g. :attr:`BatchWholeBodyIK.datas` after a
                solve (not the simulation's data, whose velocities are not zero).
            forces: (N, 2, 3) force the floor applies on the left / right foot (N, world); a
                zero row (swing foot) is skipped.
            points: (N, 2, 3) world points where those forces act (m), e.g. the desired CoPs.
            moments: optional (N, 2, 3) contact torques about ``points`` (N·m, world).

        Returns:
            τ (N, 12) = [g(q) − Σ Jᵀ F]_legs; :attr:`generalized` holds all nv columns.
        """
        n = self.n
        if len(datas) != n:
            raise ValueError(f"datas must hold {n} MjData, got {len(datas)}")
        return self._torques(
            datas,
            as_shape("forces", forces, (n, 2, 3)),
            as_shape("points", points, (n, 2, 3)),
            None if moments is None else as_shape("moments", moments, (n, 2, 3)),
        )

    def _torques(
        self,
        datas: Sequence[mujoco.MjData],
        forces: _F64,
        points: _F64,
        moments: _F64 | None,
    ) -> _F64:
        """:meth:`torques` on float arrays of the right shapes."""
        model = self.model
        if np.count_nonzero(np.array([d.qvel for d in datas])) or np.count_nonzero(
            np.array([d.cvel for d in datas])
        ):
            raise ValueError("static inverse dynamics needs data with zero qvel and cvel")
        neg_f, neg_m = self._neg_force, self._neg_moment
        np.negative(forces, out=neg_f)
        self._points[:] = points
        if moments is None:
            neg_m[:] = 0.0
            loaded = neg_f.any(axis=2).tolist()
        else:
            np.negative(moments, out=neg_m)
            loaded = (neg_f.any(axis=2) | neg_m.any(axis=2)).tolist()
        rne, gen_v = mujoco.mj_rne, self._gen_v
        for d, g in zip(datas, gen_v, strict=True):
            rne(model, d, 0, g)  # qvel = 0: gravity only
        self.gravity[:] = self.generalized
        apply_ft, (left, right) = mujoco.mj_applyFT, self._feet
        for d, g, (wl, wr), (ll, lr) in zip(datas, gen_v, self._wrench_v, loaded, strict=True):
            if ll:  # adds Jᵀ(−F) + J_rᵀ(−M) at the point
                apply_ft(model, d, *wl, left, g)
            if lr:
                apply_ft(model, d, *wr, right, g)
        return self.generalized[:, self._legs].copy()


class StaticFeedforward:
    """Leg torque feed-forward τ = [g(q) − Σ Jᵀ F]_legs from desired foot forces: a
    :class:`BatchStaticFeedforward` of one robot with single-robot shapes.

    Args:
        robot: the loaded robot (model, leg dofs, foot bodies).

    Attributes:
        batch: the underlying :class:`BatchStaticFeedforward` (N = 1).
    """

    def __init__(self, robot: LoadedRobot) -> None:
        self.batch = BatchStaticFeedforward(robot, 1)
        self.robot = robot
        self.model = robot.model

    @property
    def generalized(self) -> _F64:
        """(nv,) g(q) − Σ Jᵀ[F; M] of the last call (N, N·m). Rows 0:3 are the free joint's
        linear dofs (world frame), rows 3:6 its angular dofs (pelvis frame): the base wrench
        imbalance, ≈ 0 for a consistent force distribution."""
        return self.batch.generalized[0]

    @property
    def gravity(self) -> _F64:
        """(nv,) g(q) of the last call (N, N·m)."""
        return self.batch.gravity[0]

    @property
    def base_residual(self) -> _F64:
        """(6,) floating-base rows of :attr:`generalized`: net force (N, world), moment (N·m,
        pelvis frame) the given forces leave unbalanced."""
        return self.batch.base_residual[0]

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
        tau = self.batch._torques(
            (data,),
            as_shape("forces", forces, (2, 3))[None],
            as_shape("points", points, (2, 3))[None],
            None if moments is None else as_shape("moments", moments, (2, 3))[None],
        )
        return tau[0]
