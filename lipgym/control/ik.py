"""Whole-body inverse kinematics: damped least squares on MuJoCo task Jacobians.

Unknowns (18): the floating base (pelvis position and orientation, the free joint's 6 DoF) and
the 12 leg joints (left then right, each hip pitch, roll, yaw, knee, ankle pitch, roll). Arms and
waist stay where :meth:`WholeBodyIK.reset` put them (the crouch by default).

Tasks (18 rows, square), all in the world frame, SI units:

====  =====================================================================
rows  task
====  =====================================================================
0:3   whole-body CoM position (m), ``subtree_com`` of the pelvis
3:6   pelvis orientation (rad, rotation vector of R_des R_curᵀ)
6:9   left foot body origin (the ankle-roll link frame) position (m)
9:12  left foot orientation (rad)
12:15 right foot position (m)
15:18 right foot orientation (rad)
====  =====================================================================

Each solve starts from the previous solution plus the previous solve's change (a secant predictor,
:attr:`IKConfig.extrapolate`). Each iteration linearises with ``mj_jacSubtreeCom`` /
``mj_jacBody`` (after ``mj_kinematics`` and ``mj_comPos``) and takes the damped step
Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e with λ² = λ₀² + w‖e‖², integrated on the configuration manifold with
``mj_integratePos``; leg joints are then clipped to their ranges. The Jacobian is kept while the
configuration does not change (:meth:`WholeBodyIK.velocities` after a solve computes it once).

The IK owns its ``MjData`` (never the simulation's); after a solve ``ik.data`` holds the solution
with kinematics and ``subtree_com``/``cinert`` current and zero velocity (ready for
:class:`lipgym.control.feedforward.StaticFeedforward`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import blas, lapack

from lipgym.errors import ConfigError
from lipgym.robots.model import LoadedRobot

__all__ = ["IKConfig", "IKResult", "WholeBodyIK"]

_F64 = NDArray[np.float64]
N_TASK = 18


@dataclass(frozen=True)
class IKConfig:
    """Whole-body IK settings.

    Attributes:
        max_iters: Newton/DLS iterations per :meth:`WholeBodyIK.solve` at most.
        tol: stop when every task error norm is below this (m for positions, rad for rotations).
        damping: constant part λ₀ of the damping (task units, m or rad); small, the task is square
            and well conditioned away from a straight knee.
        error_damping: w of the error-dependent part: λ² = λ₀² + w·‖e‖² (Levenberg–Marquardt as
            in Sugihara 2011), so unreachable targets (straight knee) give bounded, smooth steps
            while the convergence near a solution stays quadratic. :meth:`WholeBodyIK.velocities`
            uses λ₀ only.
        max_step: cap on ``max |Δq|`` of one iteration (m or rad); larger steps are scaled down.
        clip_limits: clip the leg joints to their ``jnt_range`` after every iteration.
        extrapolate: start each solve from the previous solution plus the previous solve's change
            (a secant predictor; the targets of a smooth trajectory sampled at a fixed rate then
            need about one DLS step instead of two). Off: start from the previous solution.
            :meth:`WholeBodyIK.reset` clears the history.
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
class IKResult:
    """One :meth:`WholeBodyIK.solve` (arrays are copies).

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


class WholeBodyIK:
    """Whole-body IK for a floating-base biped on its own ``MjData`` (see the module docstring).

    Args:
        robot: the loaded robot (model, leg ids, pelvis, crouch).
        config: solver settings.

    Attributes:
        data: the IK's ``MjData``; after :meth:`solve` its ``qpos`` is the solution, kinematics and
            CoM quantities current, ``qvel`` zero.
        config: the settings.
    """

    def __init__(self, robot: LoadedRobot, config: IKConfig | None = None) -> None:
        self.robot = robot
        self.config = IKConfig() if config is None else config
        model = robot.model
        self.model = model
        self.data = mujoco.MjData(model)
        root_jnt = int(model.body_jntadr[robot.pelvis_id])
        if root_jnt < 0 or model.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("the pelvis must carry the free joint")
        base_dof = int(model.jnt_dofadr[root_jnt])
        self._cols = np.concatenate([np.arange(base_dof, base_dof + 6), robot.leg_dof_adr])
        self._leg_qadr = robot.leg_qpos_adr
        jnt = np.concatenate([leg.joint_ids for leg in robot.legs])
        self._lo_list = model.jnt_range[jnt, 0].tolist()
        self._hi_list = model.jnt_range[jnt, 1].tolist()
        adr = self._leg_qadr
        contiguous = bool(np.all(np.diff(adr) == 1))
        self._leg_q = slice(int(adr[0]), int(adr[-1]) + 1) if contiguous else adr
        self._limited = bool(model.jnt_limited[jnt].all())
        self._pelvis = robot.pelvis_id
        self._feet = tuple(leg.foot_body_id for leg in robot.legs)

        nv = model.nv
        self._jfull = np.zeros((N_TASK, nv))
        self._jac = np.zeros((N_TASK, N_TASK))
        self._err = np.zeros(N_TASK)
        self._dq = np.zeros(N_TASK)
        self._qvel = np.zeros(nv)
        self._step = np.zeros(nv)  # the last solve's change of configuration (qvel layout)
        self._start = np.zeros(model.nq)
        self._has_step = False
        self._chol = np.eye(N_TASK)
        self._quat_des = np.zeros((3, 4))  # pelvis, left foot, right foot
        self._pos_des = np.zeros((3, 3))  # CoM, left foot, right foot
        self._res = np.zeros(3)
        self._xdot = np.zeros(N_TASK)
        self._lam2 = self.config.damping**2
        self._eye = np.asfortranarray(np.eye(N_TASK))
        self._chol_lam2 = -1.0
        self._jac_valid = False
        self._norms = [0.0] * 6
        # cached views (MjData buffers never move): (target, current, error block) per task
        d, e = self.data, self._err
        bodies = (self._pelvis, *self._feet)
        self._pos_views = [
            (self._pos_des[0], d.subtree_com[self._pelvis], e[0:3]),
            (self._pos_des[1], d.xpos[self._feet[0]], e[6:9]),
            (self._pos_des[2], d.xpos[self._feet[1]], e[12:15]),
        ]
        self._rot_views = [
            (self._quat_des[k], d.xquat[b], e[6 * k + 3 : 6 * k + 6]) for k, b in enumerate(bodies)
        ]
        self._clipped = 0
        self.base_velocity = np.zeros(6)
        self.reset()

    # --- state -------------------------------------------------------------------------------

    def reset(self, qpos: ArrayLike | None = None) -> None:
        """Set the IK configuration (warm start) to ``qpos`` (nq,), default ``robot.crouch_qpos``.

        Non-leg joints (arms, waist) keep these values in every later solve.
        """
        q = self.robot.crouch_qpos if qpos is None else np.asarray(qpos, dtype=float)
        if q.shape != (self.model.nq,):
            raise ValueError(f"qpos must have shape ({self.model.nq},), got {q.shape}")
        self.data.qpos[:] = q
        self.data.qvel[:] = 0.0
        self._has_step = False
        self._forward()

    def _forward(self) -> None:
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        self._jac_valid = False

    def task_values(self) -> tuple[_F64, _F64, _F64, _F64]:
        """Current task values (copies): com (3,), pelvis_rot (3, 3), foot_pos (2, 3),
        foot_rot (2, 3, 3), in the world (m, rotation matrices)."""
        d = self.data
        feet = list(self._feet)
        return (
            d.subtree_com[self._pelvis].copy(),
            d.xmat[self._pelvis].reshape(3, 3).copy(),
            d.xpos[feet].copy(),
            d.xmat[feet].reshape(2, 3, 3).copy(),
        )

    # --- internals ---------------------------------------------------------------------------

    def _error(self) -> list[float]:
        """Task error e = target − current into ``self._err``; returns the six block norms."""
        res, sub, rot = self._res, mujoco.mju_subQuat, mujoco.mju_rotVecQuat
        for des, cur, out in self._pos_views:
            np.subtract(des, cur, out=out)
        for des, cur, out in self._rot_views:
            sub(res, des, cur)  # cur · exp(res) = des, res in the body frame
            rot(out, res, cur)  # to the world
        e = self._err.tolist()
        self._norms = norms = [
            math.sqrt(e[i] * e[i] + e[i + 1] * e[i + 1] + e[i + 2] * e[i + 2])
            for i in range(0, N_TASK, 3)
        ]
        return norms

    def _jacobian(self) -> None:
        """Task Jacobian (18, 18) at the current configuration (kept until it changes)."""
        m, d, jf = self.model, self.data, self._jfull
        mujoco.mj_jacSubtreeCom(m, d, jf[0:3], self._pelvis)
        mujoco.mj_jacBody(m, d, None, jf[3:6], self._pelvis)
        left, right = self._feet
        mujoco.mj_jacBody(m, d, jf[6:9], jf[9:12], left)
        mujoco.mj_jacBody(m, d, jf[12:15], jf[15:18], right)
        np.take(jf, self._cols, axis=1, out=self._jac)
        self._jac_valid = True
        self._chol_lam2 = -1.0

    def _dls(self, rhs: _F64, lam2: float, out: _F64) -> _F64:
        """out = Jᵀ (J Jᵀ + λ² I)⁻¹ rhs at the current configuration (J and the Cholesky factor
        are computed when stale)."""
        if not self._jac_valid:
            self._jacobian()
        jac = self._jac
        if lam2 != self._chol_lam2:
            eye = self._eye
            # upper triangle of J Jᵀ + λ² I (jac.T is the Fortran view of J; trans=1: J Jᵀ)
            a = blas.dsyrk(1.0, jac.T, beta=max(lam2, 1e-14), c=eye, trans=1)
            self._chol, info = lapack.dpotrf(a, lower=0, clean=0, overwrite_a=1)
            if info != 0:
                raise np.linalg.LinAlgError("IK: J Jᵀ + λ² I not positive definite")
            self._chol_lam2 = lam2
        y, _ = lapack.dpotrs(self._chol, rhs, lower=0)
        return np.matmul(jac.T, y, out=out)

    def _clip(self) -> int:
        """Clip the leg joints to their ranges; the number of joints that were clipped."""
        qpos = self.data.qpos
        q = qpos[self._leg_q].tolist()
        n = 0
        for i, (x, lo, hi) in enumerate(zip(q, self._lo_list, self._hi_list, strict=True)):
            if x < lo:
                q[i], n = lo, n + 1
            elif x > hi:
                q[i], n = hi, n + 1
        if n:
            qpos[self._leg_q] = q
        return n

    # --- API ---------------------------------------------------------------------------------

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
        cfg = self.config
        self._pos_des[0] = com
        self._pos_des[1:] = foot_pos
        mujoco.mju_mat2Quat(self._quat_des[0], np.asarray(pelvis_rot, dtype=float).reshape(9))
        frot = np.asarray(foot_rot, dtype=float).reshape(2, 9)
        mujoco.mju_mat2Quat(self._quat_des[1], frot[0])
        mujoco.mju_mat2Quat(self._quat_des[2], frot[1])

        qvel, cols, qpos = self._qvel, self._cols, self.data.qpos
        start = self._start
        start[:] = qpos
        clipped = self._clipped
        if cfg.extrapolate and self._has_step:  # secant predictor: repeat the last solve's step
            mujoco.mj_integratePos(self.model, qpos, self._step, 1.0)
            clipped = self._clip() if cfg.clip_limits and self._limited else 0
            self._forward()
        norms = self._error()
        it = 0
        while max(norms) > cfg.tol and it < cfg.max_iters:
            e2 = sum(n * n for n in norms)
            # Levenberg–Marquardt damping (Sugihara 2011): heavy far from a solution or for
            # unreachable targets, vanishing near one (quadratic convergence kept)
            lam2 = self._lam2 + cfg.error_damping * e2
            dq = self._dls(self._err, lam2, self._dq)  # reuses J when valid at this qpos
            big = float(np.abs(dq).max())
            if big > cfg.max_step:
                dq *= cfg.max_step / big
            qvel[cols] = dq
            mujoco.mj_integratePos(self.model, qpos, qvel, 1.0)
            clipped = self._clip() if cfg.clip_limits and self._limited else 0
            self._forward()
            norms = self._error()
            it += 1
        self._clipped = clipped
        mujoco.mj_differentiatePos(self.model, self._step, 1.0, start, qpos)
        self._has_step = True
        return IKResult(
            qpos=qpos.copy(),
            leg_qpos=qpos[self._leg_q].copy(),
            iterations=it,
            converged=max(norms) <= cfg.tol,
            com_error=norms[0],
            pelvis_error=norms[1],
            foot_pos_error=np.array((norms[2], norms[4])),
            foot_rot_error=np.array((norms[3], norms[5])),
            clipped=clipped,
        )

    def velocities(
        self,
        com_vel: ArrayLike,
        pelvis_angvel: ArrayLike,
        foot_vel: ArrayLike,
        foot_angvel: ArrayLike,
    ) -> _F64:
        """Leg joint velocities (12,) (rad/s) realising the task velocities at the last solution.

        q̇ = Jᵀ (J Jᵀ + λ₀² I)⁻¹ ẋ ≈ J⁻¹ ẋ with the task Jacobian at the solution; the base part is
        kept in ``self.base_velocity`` (6,: linear world, angular in the pelvis frame, as in
        ``qvel``). Use it as the velocity feed-forward of the joint PD.

        Args:
            com_vel: (3,) CoM velocity (m/s, world).
            pelvis_angvel: (3,) pelvis angular velocity (rad/s, world).
            foot_vel: (2, 3) foot body origin velocities (m/s, world).
            foot_angvel: (2, 3) foot angular velocities (rad/s, world).
        """
        x = self._xdot
        x[0:3] = com_vel
        x[3:6] = pelvis_angvel
        fv = np.asarray(foot_vel, dtype=float)
        fw = np.asarray(foot_angvel, dtype=float)
        x[6:9], x[9:12], x[12:15], x[15:18] = fv[0], fw[0], fv[1], fw[1]
        qd = self._dls(x, self._lam2, np.empty(N_TASK))
        self.base_velocity = qd[:6]
        return qd[6:]
