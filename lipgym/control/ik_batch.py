"""Whole-body inverse kinematics of N robots at once: damped least squares on MuJoCo task Jacobians.

Unknowns (18 per robot): the floating base (pelvis position and orientation, the free joint's 6
DoF) and the 12 leg joints (left then right, each hip pitch, roll, yaw, knee, ankle pitch, roll).
Arms and waist stay where :meth:`BatchWholeBodyIK.reset` put them (the crouch by default).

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
configuration does not change (:meth:`BatchWholeBodyIK.velocities` after a solve computes it once).

Each robot owns an ``MjData`` (never the simulation's). The MuJoCo calls (kinematics, Jacobians,
quaternion differences, manifold integration) and the 18×18 Cholesky factor and solve (LAPACK
``dposv``, cheaper per robot than NumPy's batched solvers) run per robot; everything else (task
errors and norms, J Jᵀ + λ² I, step caps, joint clipping, convergence) on (N, ...) arrays, with
the operations of the single-robot formulation in the same order, so a robot's result does not
depend on the batch. A robot that has converged or used ``max_iters`` steps takes no further
step: each robot's result is the one it gets solved alone.
After a solve ``ik.datas[i]`` holds robot i's solution with kinematics and ``subtree_com``/
``cinert`` current and zero velocity (ready for the static feed-forward,
:mod:`lipgym.control.feedforward`).
"""

from __future__ import annotations

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import lapack

from lipgym.control.ik_config import BatchIKResult, IKConfig, as_shape
from lipgym.robots.model import LoadedRobot

__all__ = ["N_TASK", "BatchWholeBodyIK"]

_F64 = NDArray[np.float64]
N_TASK = 18
_max, _sum = np.maximum.reduce, np.add.reduce  # the ndarray methods without their wrappers


class BatchWholeBodyIK:
    """Whole-body IK of ``n`` floating-base bipeds, one ``MjData`` each (see the module docstring).

    Args:
        robot: the loaded robot (model, leg ids, pelvis, crouch).
        n: number of robots N (>= 1).
        config: solver settings, shared by the robots.

    Attributes:
        datas: the N ``MjData``; after :meth:`solve` ``datas[i].qpos`` is robot i's solution,
            kinematics and CoM quantities current, ``qvel`` zero.
        config: the settings.
        base_velocity: (N, 6) base part of the last :meth:`velocities` (linear world, angular in
            the pelvis frame, as in ``qvel``).
    """

    def __init__(self, robot: LoadedRobot, n: int, config: IKConfig | None = None) -> None:
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be a positive int, got {n!r}")
        self.n = n = int(n)
        self.robot = robot
        self.config = cfg = IKConfig() if config is None else config
        self.model = model = robot.model
        self.datas = datas = [mujoco.MjData(model) for _ in range(n)]
        root_jnt = int(model.body_jntadr[robot.pelvis_id])
        if root_jnt < 0 or model.jnt_type[root_jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError("the pelvis must carry the free joint")
        base_dof = int(model.jnt_dofadr[root_jnt])
        self._cols = np.concatenate([np.arange(base_dof, base_dof + 6), robot.leg_dof_adr])
        jnt = np.concatenate([leg.joint_ids for leg in robot.legs])
        adr = robot.leg_qpos_adr
        contiguous = bool(np.all(np.diff(adr) == 1))
        self._leg_q = slice(int(adr[0]), int(adr[-1]) + 1) if contiguous else adr
        self._lo = np.full(model.nq, -np.inf)  # the leg joints' ranges, no bound elsewhere
        self._hi = np.full(model.nq, np.inf)
        self._lo[adr], self._hi[adr] = model.jnt_range[jnt, 0], model.jnt_range[jnt, 1]
        self._clip_on = cfg.clip_limits and bool(model.jnt_limited[jnt].all())
        self._pelvis = pelvis = robot.pelvis_id
        self._feet = feet = tuple(leg.foot_body_id for leg in robot.legs)

        self._everyone = list(range(n))
        self._jfull = np.zeros((n, N_TASK, model.nv))
        c0 = int(self._cols[0])
        if np.array_equal(self._cols, np.arange(c0, c0 + N_TASK)):  # a view, no gather
            self._cols = slice(c0, c0 + N_TASK)
            self._jac = self._jfull[:, :, self._cols]
        else:
            self._jac = np.zeros((n, N_TASK, N_TASK))
        self._jac_t = self._jac.transpose(0, 2, 1)
        self._gram = np.zeros((n, N_TASK, N_TASK))
        self._gram_diag = self._gram.reshape(n, N_TASK * N_TASK)[:, :: N_TASK + 1]  # a view
        self._err = np.zeros((n, N_TASK))
        self._err_pos = self._err.reshape(n, 6, 3)[:, 0::2]  # CoM, left, right foot rows (views)
        self._err_blocks = self._err.reshape(n, 6, 3)
        # the DLS right-hand sides, solved in place: the task errors (those of the robots that
        # step are recomputed after the step) or the task velocities
        self._y = self._err
        self._y_col = self._y[:, :, None]
        self._qvel = np.zeros((n, model.nv))
        self._step = np.zeros((n, model.nv))  # each robot's last change of configuration
        self._quat_des = np.zeros((n, 3, 4))  # pelvis, left foot, right foot
        self._rot_des = np.zeros((n, 3, 9))  # the same as rotation matrices
        self._pos_des = np.zeros((n, 3, 3))  # CoM, left foot, right foot
        self._res = np.zeros(3)
        self._lam2 = cfg.damping**2
        self._beta0 = np.full(n, max(self._lam2, 1e-14))
        self._floor = self._lam2 < 1e-14  # else λ² >= λ₀² needs no floor
        # per-robot state (Python lists: read one robot at a time)
        self._has_step = [False] * n
        self._valid = [False] * n  # Jacobian current
        self._clipped = np.zeros(n, dtype=np.int64)
        # per-robot views (MjData buffers never move)
        self._qpos_v = [d.qpos for d in datas]
        self._pos_v = [
            a for d in datas for a in (d.subtree_com[pelvis], *(d.xpos[f] for f in feet))
        ]
        bodies = (pelvis, *feet)
        self._rot_v = [
            tuple(
                a
                for k, b in enumerate(bodies)
                for a in (self._quat_des[i, k], d.xquat[b], self._err[i, 6 * k + 3 : 6 * k + 6])
            )
            for i, d in enumerate(datas)
        ]
        self._jac_v = [
            tuple(self._jfull[i, r : r + 3] for r in range(0, N_TASK, 3)) for i in range(n)
        ]
        self._m2q_v = [
            tuple(zip(q, r, strict=True))
            for q, r in zip(self._quat_des, self._rot_des, strict=True)
        ]
        self._gram_v = [g.T for g in self._gram]  # Fortran order: LAPACK reads them in place
        self._y_v = list(self._y)
        self._qvel_v, self._step_v = list(self._qvel), list(self._step)
        self.base_velocity = np.zeros((n, 6))
        self.reset()

    # --- state -------------------------------------------------------------------------------

    def reset(self, qpos: ArrayLike | None = None, mask: ArrayLike | None = None) -> None:
        """Set the configurations (warm starts) of the robots selected by ``mask`` (N,) bool
        (default all) to their rows of ``qpos`` (N, nq), default ``robot.crouch_qpos``.

        Non-leg joints (arms, waist) keep these values in every later solve; the robots outside
        ``mask`` are not touched.
        """
        n, nq = self.n, self.model.nq
        if qpos is None:
            qpos = np.broadcast_to(self.robot.crouch_qpos, (n, nq))
        q = as_shape("qpos", qpos, (n, nq))
        if mask is None:
            rows = self._everyone
        else:
            m = np.asarray(mask)
            if m.shape != (n,) or m.dtype != np.bool_:
                raise ValueError(
                    f"mask must be a bool array of shape ({n},), got {m.dtype} {m.shape}"
                )
            rows = np.flatnonzero(m).tolist()
        for i in rows:
            d = self.datas[i]
            d.qpos[:] = q[i]
            d.qvel[:] = 0.0
            self._has_step[i] = False
        self._forward(rows, errors=False)

    def task_values(self) -> tuple[_F64, _F64, _F64, _F64]:
        """Current task values (copies): com (N, 3), pelvis_rot (N, 3, 3), foot_pos (N, 2, 3),
        foot_rot (N, 2, 3, 3), in the world (m, rotation matrices)."""
        feet, n = list(self._feet), self.n
        xmat = np.array([d.xmat for d in self.datas])
        return (
            np.array(self._pos_v[0::3]),
            xmat[:, self._pelvis].reshape(n, 3, 3),
            np.array(self._pos_v).reshape(n, 3, 3)[:, 1:],
            xmat[:, feet].reshape(n, 2, 3, 3),
        )

    # --- internals ---------------------------------------------------------------------------

    def _forward(self, rows: list[int], move: bool = True, errors: bool = True) -> None:
        """Kinematics and CoM quantities (``move``), rotation errors (``errors``: task error rows
        3:6, 9:12, 15:18) of ``rows`` at their qpos."""
        model, datas, res, valid = self.model, self.datas, self._res, self._valid
        rot_v = self._rot_v
        kin, com = mujoco.mj_kinematics, mujoco.mj_comPos
        sub, rot = mujoco.mju_subQuat, mujoco.mju_rotVecQuat
        for i in rows:
            if move:
                d = datas[i]
                kin(model, d)
                com(model, d)
                valid[i] = False
            if errors:  # pelvis, left foot, right foot: cur · exp(res) = des, res in the body
                d0, c0, e0, d1, c1, e1, d2, c2, e2 = rot_v[i]  # frame, rotated to the world
                sub(res, d0, c0)
                rot(e0, res, c0)
                sub(res, d1, c1)
                rot(e1, res, c1)
                sub(res, d2, c2)
                rot(e2, res, c2)

    def _norms(self) -> _F64:
        """Position errors of every robot into the task error; the (N, 6) block norms."""
        cur = np.array(self._pos_v).reshape(self.n, 3, 3)
        np.subtract(self._pos_des, cur, out=self._err_pos)
        e = self._err_blocks
        return np.sqrt(_sum(e * e, axis=2))  # 3 terms: summed left to right

    def _clip(self, rows: list[int]) -> None:
        """Clip the leg joints of ``rows`` to their ranges; their counts into ``self._clipped``."""
        if not self._clip_on:
            self._clipped[rows] = 0
            return
        q = np.array([self._qpos_v[i] for i in rows])
        lo, hi = self._lo, self._hi
        off = (q < lo) | (q > hi)
        if not np.count_nonzero(off):
            self._clipped[rows] = 0
            return
        count = _sum(off, axis=1)
        self._clipped[rows] = count
        for k in np.flatnonzero(count).tolist():
            self._qpos_v[rows[k]][:] = np.minimum(np.maximum(q[k], lo), hi)

    def _dls(self, rows: list[int], beta: _F64) -> _F64:
        """(len(rows), 18): Jᵢᵀ (Jᵢ Jᵢᵀ + βᵢ I)⁻¹ bᵢ for i in ``rows`` at the current
        configurations (Jacobians computed when stale); bᵢ the rows of ``self._y`` (overwritten
        by the solutions), ``beta`` (N,) the damping terms λᵢ²."""
        model, datas, valid, jac_v = self.model, self.datas, self._valid, self._jac_v
        jsub, jbody = mujoco.mj_jacSubtreeCom, mujoco.mj_jacBody
        pelvis, (left, right) = self._pelvis, self._feet
        new = False
        for i in rows:
            if not valid[i]:
                d, j = datas[i], jac_v[i]
                jsub(model, d, j[0], pelvis)
                jbody(model, d, None, j[1], pelvis)
                jbody(model, d, j[2], j[3], left)
                jbody(model, d, j[4], j[5], right)
                valid[i] = new = True
        if new and not isinstance(self._cols, slice):
            np.take(self._jfull, self._cols, axis=2, out=self._jac)
        # J Jᵀ + λ² I: the values BLAS dsyrk with β = λ² gives (LAPACK reads the upper triangle)
        np.matmul(self._jac, self._jac_t, out=self._gram)
        np.add(self._gram_diag, beta[:, None], out=self._gram_diag)
        posv, gram_v, y_v = lapack.dposv, self._gram_v, self._y_v
        for i in rows:  # Cholesky factor and solve in place (Fortran-ordered views)
            if posv(gram_v[i], y_v[i], lower=0, overwrite_a=1, overwrite_b=1)[2] != 0:
                raise np.linalg.LinAlgError("IK: J Jᵀ + λ² I not positive definite")
        if len(rows) == self.n:
            return np.matmul(self._jac_t, self._y_col)[:, :, 0]
        return np.matmul(self._jac_t[rows], self._y_col[rows])[:, :, 0]

    # --- API ---------------------------------------------------------------------------------

    def solve(
        self,
        com: ArrayLike,
        pelvis_rot: ArrayLike,
        foot_pos: ArrayLike,
        foot_rot: ArrayLike,
    ) -> BatchIKResult:
        """Solve each robot for the configuration meeting its task targets, warm-started from its
        last one (extrapolated, see :attr:`IKConfig.extrapolate`).

        Args:
            com: (N, 3) whole-body CoM targets (m, world).
            pelvis_rot: (N, 3, 3) pelvis orientation targets (world from pelvis).
            foot_pos: (N, 2, 3) left, right foot body origin targets (m, world).
            foot_rot: (N, 2, 3, 3) left, right foot orientation targets (world from foot).

        Returns:
            The solutions after at most ``config.max_iters`` DLS steps each, with the final errors.
        """
        n = self.n
        return self._solve(
            as_shape("com", com, (n, 3)),
            as_shape("pelvis_rot", pelvis_rot, (n, 3, 3)),
            as_shape("foot_pos", foot_pos, (n, 2, 3)),
            as_shape("foot_rot", foot_rot, (n, 2, 3, 3)),
        )

    def _solve(self, com: _F64, pelvis_rot: _F64, foot_pos: _F64, foot_rot: _F64) -> BatchIKResult:
        """:meth:`solve` on float arrays of the right shapes."""
        cfg, n, model, everyone = self.config, self.n, self.model, self._everyone
        self._pos_des[:, 0] = com
        self._pos_des[:, 1:] = foot_pos
        self._rot_des[:, 0] = pelvis_rot.reshape(n, 9)
        self._rot_des[:, 1:] = foot_rot.reshape(n, 2, 9)
        m2q = mujoco.mju_mat2Quat
        for (q0, r0), (q1, r1), (q2, r2) in self._m2q_v:
            m2q(q0, r0)
            m2q(q1, r1)
            m2q(q2, r2)

        integrate, qpos_v = mujoco.mj_integratePos, self._qpos_v
        start = np.array(qpos_v)
        moved = [i for i in everyone if self._has_step[i]] if cfg.extrapolate else []
        if moved:  # secant predictor: repeat the last solve's step
            for i in moved:
                integrate(model, qpos_v[i], self._step_v[i], 1.0)
            self._clip(moved)
            self._forward(moved)
            self._forward([i for i in everyone if not self._has_step[i]], move=False)
        else:
            self._forward(everyone, move=False)
        norms = self._norms()
        it = [0] * n
        qvel, qvel_v, cols, tol, cap = self._qvel, self._qvel_v, self._cols, cfg.tol, cfg.max_step
        for _ in range(cfg.max_iters):
            worst = _max(norms, axis=1).tolist()
            rows = [i for i in everyone if worst[i] > tol]
            if not rows:
                break
            # Levenberg–Marquardt damping (Sugihara 2011): heavy far from a solution or for
            # unreachable targets, vanishing near one (quadratic convergence kept); the six
            # squares are summed left to right
            lam2 = self._lam2 + cfg.error_damping * _sum(norms * norms, axis=1)
            dq = self._dls(rows, np.maximum(lam2, 1e-14) if self._floor else lam2)
            big = _max(np.abs(dq), axis=1).tolist()
            for k, b in enumerate(big):
                if b > cap:
                    dq[k] *= cap / b
            if isinstance(cols, slice):
                qvel[rows, cols] = dq
            else:
                qvel[np.ix_(rows, cols)] = dq
            for i in rows:
                integrate(model, qpos_v[i], qvel_v[i], 1.0)
                it[i] += 1
            self._clip(rows)
            self._forward(rows)
            norms = self._norms()
        diff = mujoco.mj_differentiatePos
        for step, q0, q in zip(self._step_v, start, qpos_v, strict=True):
            diff(model, step, 1.0, q0, q)
        self._has_step = [True] * n
        qpos = np.array(qpos_v)
        return BatchIKResult(
            qpos=qpos,
            leg_qpos=qpos[:, self._leg_q].copy(),
            iterations=np.array(it),
            converged=_max(norms, axis=1) <= tol,
            com_error=norms[:, 0],
            pelvis_error=norms[:, 1],
            foot_pos_error=norms[:, 2::2],
            foot_rot_error=norms[:, 3::2],
            clipped=self._clipped.copy(),
        )

    def velocities(
        self,
        com_vel: ArrayLike,
        pelvis_angvel: ArrayLike,
        foot_vel: ArrayLike,
        foot_angvel: ArrayLike,
    ) -> _F64:
        """Leg joint velocities (N, 12) (rad/s) realising the task velocities at the last
        solutions.

        q̇ = Jᵀ (J Jᵀ + λ₀² I)⁻¹ ẋ ≈ J⁻¹ ẋ with each robot's task Jacobian at its solution; the
        base part is kept in :attr:`base_velocity` (N, 6). Use it as the velocity feed-forward of
        the joint PD.

        Args:
            com_vel: (N, 3) CoM velocities (m/s, world).
            pelvis_angvel: (N, 3) pelvis angular velocities (rad/s, world).
            foot_vel: (N, 2, 3) foot body origin velocities (m/s, world).
            foot_angvel: (N, 2, 3) foot angular velocities (rad/s, world).
        """
        n = self.n
        return self._velocities(
            as_shape("com_vel", com_vel, (n, 3)),
            as_shape("pelvis_angvel", pelvis_angvel, (n, 3)),
            as_shape("foot_vel", foot_vel, (n, 2, 3)),
            as_shape("foot_angvel", foot_angvel, (n, 2, 3)),
        )

    def _velocities(
        self, com_vel: _F64, pelvis_angvel: _F64, foot_vel: _F64, foot_angvel: _F64
    ) -> _F64:
        """:meth:`velocities` on float arrays of the right shapes."""
        x = self._y.reshape(self.n, 6, 3)
        x[:, 0] = com_vel
        x[:, 1] = pelvis_angvel
        x[:, 2::2] = foot_vel
        x[:, 3::2] = foot_angvel
        qd = self._dls(self._everyone, self._beta0)
        self.base_velocity = qd[:, :6]
        return qd[:, 6:]
