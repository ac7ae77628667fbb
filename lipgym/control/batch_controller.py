"""The analytical walking controller for N robots at once: the one implementation of the
control law (:class:`~lipgym.control.controller.AnalyticalController` is a batch of one).

Each tick, per robot (plain Python, event logic that differs from robot to robot): the gait
planner's horizon (:meth:`GaitPlanner.update`), the plan reference at the robot's plan time, the
online step adjustment and the recovery stepping, which may rebuild that robot's plan. Then for
every robot at once, on arrays with a leading robot axis: the measured state
(:func:`~lipgym.control.sensors.measure_contacts_batch`, ``com_state_batch``), the pelvis tilt,
the stance-foot yaw feedback, the stabilizer (:class:`BatchStabilizer`), the whole-body IK
(:class:`BatchWholeBodyIK`, one ``MjData`` per robot), the torque feed-forward and the actuator
controls

    ctrl = q_des + (k_d q̇_des + τ_ff) / k_p

(see :mod:`lipgym.control.controller`). Each robot's result is what it gets alone (the batched
pieces are bit for bit their batch of one, tested).

Robots that a tick leaves out (``active`` false: a vector env robot that resets in this step,
or one whose simulation went unstable) are computed on their previous tick's inputs and their
outputs dropped: they are reset before they are stepped again.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control.controller_config import ControllerConfig
from lipgym.control.feedforward import BatchStaticFeedforward
from lipgym.control.ik_batch import BatchWholeBodyIK
from lipgym.control.ik_config import BatchIKResult
from lipgym.control.recovery import RecoveryStepper
from lipgym.control.sensors import BatchContactMeasurement, com_state_batch, measure_contacts_batch
from lipgym.control.stabilizer_batch import BatchStabilizer, BatchStabilizerOutput
from lipgym.control.step_adjust import StepAdjuster
from lipgym.errors import ConfigError
from lipgym.gait import Command, GaitPlanner, GaitReference
from lipgym.gait.cadence import is_fast
from lipgym.robots import LoadedRobot

__all__ = [
    "BatchAnalyticalController",
    "BatchControlOutput",
    "pelvis_tilt_batch",
    "stack_references",
]

_F64 = NDArray[np.float64]

#: the GaitReference arrays the batched math reads, stacked over robots
_REF_ARRAYS = ("com_pos", "com_vel", "com_acc", "dcm", "zmp", "feet", "feet_rate", "contact")


def stack_references(refs: Sequence[GaitReference]) -> dict[str, NDArray]:
    """The references' arrays stacked over robots: ``com_pos`` (N, 2), …, ``feet`` (N, 2, 4),
    ``contact`` (N, 2) bool, ``pelvis_yaw`` and ``pelvis_yaw_rate`` (N,)."""
    out: dict[str, NDArray] = {k: np.array([getattr(r, k) for r in refs]) for k in _REF_ARRAYS}
    out["pelvis_yaw"] = np.array([r.pelvis_yaw for r in refs])
    out["pelvis_yaw_rate"] = np.array([r.pelvis_yaw_rate for r in refs])
    return out


@dataclass
class BatchControlOutput:
    """One tick of every robot (arrays with a leading robot axis N; rows of robots left out
    of the tick hold values to ignore).

    Attributes:
        ctrl: (N, nu) actuator controls.
        q_des: (N, 12) leg joint targets (rad) before the feed-forward terms.
        refs: the N plan references (``None`` for a robot never stepped).
        ref: :func:`stack_references` of ``refs``.
        stab: the stabilizer's corrections.
        ik: the whole-body IK solutions of this tick (the last solve's on a tick that
            extrapolated, ``ik_every`` > 1).
        com, com_vel: (N, 3) measured CoM (m) and its velocity (m/s).
        contacts: the measured contacts.
        tick_time: wall time of the tick (s).
    """

    ctrl: _F64
    q_des: _F64
    refs: list[GaitReference | None]
    ref: dict[str, NDArray]
    stab: BatchStabilizerOutput
    ik: BatchIKResult | None
    com: _F64
    com_vel: _F64
    contacts: BatchContactMeasurement
    tick_time: float


def pelvis_tilt_batch(datas: Sequence[mujoco.MjData], qadr: int, dadr: int) -> tuple[_F64, _F64]:
    """Pelvis (roll, pitch) (rad) w.r.t. gravity in the pelvis frame, (K, 2), and their rates
    (rad/s, the body-frame angular velocity x, y), (K, 2), of K simulations (``qadr``, ``dadr``:
    the free joint's qpos and dof addresses)."""
    quat = np.array([d.qpos[qadr + 3 : qadr + 7] for d in datas])
    w, x, y, z = quat.T
    # third row of the rotation matrix: world z expressed in the pelvis frame
    gx = 2 * (x * z - w * y)
    gy = 2 * (y * z + w * x)
    gz = 1 - 2 * (x * x + y * y)
    tilt = np.stack([np.arctan2(gy, gz), np.arctan2(-gx, gz)], axis=1)
    return tilt, np.array([d.qvel[dadr + 3 : dadr + 5] for d in datas])


def _rot_z(yaw: _F64) -> _F64:
    """(..., 3, 3) rotations about z by ``yaw`` (rad)."""
    c, s = np.cos(yaw), np.sin(yaw)
    r = np.zeros((*np.shape(yaw), 3, 3))
    r[..., 0, 0], r[..., 0, 1], r[..., 1, 0], r[..., 1, 1] = c, -s, s, c
    r[..., 2, 2] = 1.0
    return r


class BatchAnalyticalController:
    """Plan → stabilizer → whole-body IK → joint targets for ``n`` robots of one kind.

    Args:
        robot: the loaded robot (every robot's nominal model; the simulations may differ by
            domain randomization).
        config: controller settings, shared by the robots.
        n: number of robots N.

    Call :meth:`reset` for each robot before its first :meth:`step`; then :meth:`step` every
    ``control_dt`` with the N simulations.
    """

    def __init__(self, robot: LoadedRobot, config: ControllerConfig | None, n: int) -> None:
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
            raise ValueError(f"n must be an int >= 1, got {n!r}")
        self.n = n = int(n)
        self.robot = robot
        self.config = cfg = ControllerConfig() if config is None else config
        if n > 1 and cfg.ik_every != 1:
            raise ConfigError(f"a batch of robots needs ik_every = 1, got {cfg.ik_every}")
        model = robot.model
        n_sub = cfg.control_dt / model.opt.timestep
        if abs(n_sub - round(n_sub)) > 1e-6:
            raise ConfigError(
                f"control_dt ({cfg.control_dt}) must be a multiple of the physics "
                f"timestep ({model.opt.timestep})"
            )
        self.substeps = round(n_sub)
        self.ik = BatchWholeBodyIK(robot, n, cfg.ik)
        self.ff = BatchStaticFeedforward(robot, n)
        half = np.mean([leg.sole.half_size for leg in robot.legs], axis=0)
        self.stabilizer = BatchStabilizer(cfg.stabilizer, half, cfg.control_dt, n)
        self.adjusters = [StepAdjuster(cfg.step_adjust, cfg.gait) for _ in range(n)]
        self.recoveries = [RecoveryStepper(cfg.recovery, cfg.gait) for _ in range(n)]
        self.planners: list[GaitPlanner | None] = [None] * n
        self.t0 = np.zeros(n)
        self._com_height = np.zeros(n)
        self._was_contact = np.ones((n, 2), dtype=bool)
        self._tick = -1  # ticks since the last reset (ik_every > 1 means one robot)
        self._ik_cache: tuple | None = None  # (ik, q, q̇, τ, t (N,)) of the last IK solve
        self._times = np.zeros(n)
        self._refs: list[GaitReference | None] = [None] * n
        # the measurement of observe(), reused by the next step() at the same instant
        self._cache: list[tuple | None] = [None] * n
        self._contacts = BatchContactMeasurement(n)
        self._obs_contacts: dict[int, BatchContactMeasurement] = {}
        self._observed: tuple | None = None
        self._com = np.zeros((n, 3))
        self._com_vel = np.zeros((n, 3))
        spec = robot.spec
        self._kp = np.tile(np.asarray(spec.leg_kp), 2)
        self._kd = np.tile(np.asarray(spec.leg_kd), 2)
        self._ff_mask = np.tile(np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0]), 2)
        self._leg_act = robot.leg_actuator_ids
        root = int(model.body_jntadr[robot.pelvis_id])
        self._qadr = int(model.jnt_qposadr[root])
        self._dadr = int(model.jnt_dofadr[root])
        self._feet = [leg.foot_body_id for leg in robot.legs]
        self._sole_c = np.array([leg.sole.centre for leg in robot.legs])  # (2, 3) foot frame
        self._mass = robot.mass
        self._ctrl = np.tile(robot.crouch_ctrl, (n, 1))
        self._hip_cols = np.array([0, 1, 6, 7])
        self._ankle_cols = np.array([4, 5, 10, 11])

    # ------------------------------------------------------------------ per robot
    def reset(self, i: int, data: mujoco.MjData, command: Command | None = None) -> None:
        """Start robot ``i`` walking from the current (standing) state of ``data``."""
        model = self.robot.model
        mujoco.mj_forward(model, data)
        self.t0[i] = float(data.time)
        (com,), (com_vel,) = com_state_batch([model], [data], self.robot)
        feet = []
        for leg in self.robot.legs:
            sole = leg.sole.to_world(data.xpos[leg.foot_body_id], data.xmat[leg.foot_body_id])
            r = data.xmat[leg.foot_body_id].reshape(3, 3)
            feet.append(np.array([sole[0], sole[1], math.atan2(r[1, 0], r[0, 0])]))
        self.planners[i] = GaitPlanner(
            self.config.gait, feet[0], feet[1], com[:2], com_vel[:2], t0=0.0, command=command
        )
        mask = np.zeros(self.n, dtype=bool)
        mask[i] = True
        self.stabilizer.reset(mask)
        self.adjusters[i].reset()
        self.recoveries[i].reset()
        self._cache[i] = None
        self._observed = None
        self._tick = -1
        self._ik_cache = None
        qpos = np.array([d.qpos for d in self.ik.datas])
        qpos[i] = data.qpos
        self.ik.reset(qpos, mask)
        self._was_contact[i] = True
        self._com_height[i] = float(com[2])
        self._ctrl[i] = self.robot.crouch_ctrl

    def planner(self, i: int) -> GaitPlanner:
        """Robot ``i``'s gait planner (after its :meth:`reset`)."""
        p = self.planners[i]
        if p is None:
            raise RuntimeError("call reset() before using the controller")
        return p

    def time(self, i: int, data: mujoco.MjData) -> float:
        """Plan time (s) of robot ``i`` at ``data.time``."""
        return float(data.time) - float(self.t0[i])

    def observe(
        self,
        index: Sequence[int],
        models: Sequence[mujoco.MjModel],
        datas: Sequence[mujoco.MjData],
    ) -> tuple[list[GaitReference], BatchContactMeasurement, _F64, _F64]:
        """The plan references and measurements of the robots ``index`` (their ``models`` and
        ``datas``, in that order), without advancing anything.

        Returns ``(refs, contacts, com (K, 3), com_vel (K, 3))`` for the K robots; ``contacts``
        is refilled by the next call for as many robots.
        """
        k = len(index)
        out = self._obs_contacts.get(k)
        if out is None:
            out = self._obs_contacts[k] = BatchContactMeasurement(k)
        contacts = measure_contacts_batch(models, datas, self.robot, out=out)
        com, com_vel = com_state_batch(models, datas, self.robot)
        refs = []
        for i, data in zip(index, datas, strict=True):
            planner = self.planner(i)
            ref = planner.reference(self.time(i, data))
            refs.append(ref)
            self._cache[i] = (float(data.time), planner.plan, ref)
        # the next step() at the same instant reuses a measurement of every robot
        full = list(index) == list(range(self.n))
        self._observed = (contacts, com, com_vel) if full else None
        return refs, contacts, com, com_vel

    # ------------------------------------------------------------------ tick
    def step(
        self,
        models: Sequence[mujoco.MjModel],
        datas: Sequence[mujoco.MjData],
        zmp_offsets: _F64 | None = None,
        active: NDArray[np.bool_] | None = None,
    ) -> BatchControlOutput:
        """One control tick of the N robots at their ``datas[i].time``.

        ``zmp_offsets`` (N, 2) (m, world, or ``None``) shift the ZMP each stabilizer aims at
        (a plan-space residual; the DCM reference stays the plan's). ``active`` (N,) bool: the
        robots this tick is for (default all); see the module docstring for the others.
        """
        tic = time.perf_counter()
        n, cfg = self.n, self.config
        rows = list(range(n)) if active is None else np.flatnonzero(active).tolist()
        full = len(rows) == n
        times = self._times
        for i in rows:
            times[i] = t = float(datas[i].time) - float(self.t0[i])
            self.planners[i].update(t)  # type: ignore[union-attr]
        # the measured state: observe()'s when it measured every robot at this instant
        obs = self._observed
        self._observed = None
        if (
            full
            and obs is not None
            and all(
                self._cache[i] is not None and self._cache[i][0] == float(datas[i].time)
                for i in rows
            )
        ):
            contacts, com, com_vel = obs
        elif full:
            contacts = measure_contacts_batch(models, datas, self.robot, out=self._contacts)
            com, com_vel = com_state_batch(models, datas, self.robot)
        else:  # a sub-batch; the rows left out keep their last values
            k = len(rows)
            sub = self._obs_contacts.get(k)
            if sub is None:
                sub = self._obs_contacts[k] = BatchContactMeasurement(k)
            sm, sd = [models[i] for i in rows], [datas[i] for i in rows]
            sub = measure_contacts_batch(sm, sd, self.robot, out=sub)
            c, v = com_state_batch(sm, sd, self.robot)
            contacts = self._contacts
            for name in _CONTACT_ARRAYS:
                getattr(contacts, name)[rows] = getattr(sub, name)
            contacts.non_foot_contact[rows] = sub.non_foot_contact
            com, com_vel = self._com, self._com_vel
            com[rows], com_vel[rows] = c, v
        # per robot: the plan reference, touchdowns, step adjustment, recovery stepping
        refs = self._refs
        step_adjust, recovery = cfg.step_adjust.enabled, cfg.recovery.enabled
        for i in rows:
            planner, t = self.planners[i], float(times[i])
            cache, self._cache[i] = self._cache[i], None
            if cache is not None and cache[0] == float(datas[i].time) and cache[1] is planner.plan:
                ref = cache[2]
            else:
                ref = planner.reference(t)  # type: ignore[union-attr]
            now = ref.contact.tolist()
            was = self._was_contact[i].tolist()
            touchdown = (now[0] and not was[0]) or (now[1] and not was[1])
            self._was_contact[i] = now
            if step_adjust and self.adjusters[i].update(
                planner, t, com[i, :2], com_vel[i, :2], touchdown=touchdown
            ):
                ref = planner.reference(t)  # type: ignore[union-attr]
            if recovery and self.recoveries[i].update(planner, t, com[i], com_vel[i], ref.dcm):
                ref = planner.reference(t)  # type: ignore[union-attr]
            refs[i] = ref
        r = stack_references(refs)  # type: ignore[arg-type]
        return self._tick_arrays(datas, r, contacts, com, com_vel, zmp_offsets, tic)

    def _attitude_gains(self) -> _F64 | None:
        """(N,) pelvis attitude gain of each robot: ``stabilizer.fast_attitude_gain`` where its
        command walks the fast gait (:func:`~lipgym.gait.cadence.is_fast`), else
        ``attitude_gain``; None where no robot is on the fast gait (the config's gain)."""
        cfg = self.config
        fast_gain = cfg.stabilizer.fast_attitude_gain
        if fast_gain is None:
            return None
        fast = [
            p is not None and not p.stopping and is_fast(p.command, cfg.gait) for p in self.planners
        ]
        if not any(fast):
            return None
        return np.where(fast, float(fast_gain), cfg.stabilizer.attitude_gain)

    def _tick_arrays(self, datas, r, contacts, com, com_vel, zmp_offsets, tic):
        """The batched part of :meth:`step` on every robot's row."""
        n, cfg = self.n, self.config
        tilt, tilt_rate = pelvis_tilt_batch(datas, self._qadr, self._dadr)
        zmp_ref = r["zmp"] if zmp_offsets is None else r["zmp"] + zmp_offsets
        stab = self.stabilizer.step(
            omega=cfg.gait.omega,
            zmp_ref=zmp_ref,
            dcm_ref=r["dcm"],
            com=com,
            com_vel=com_vel,
            contact_plan=r["contact"],
            sole_centres=contacts.sole_centre,
            foot_yaws=r["feet"][:, :, 3],
            foot_fz=contacts.fz,
            foot_force=contacts.wrench_force,
            foot_torque=contacts.wrench_torque,
            zmp_measured=contacts.zmp,
            pelvis_tilt=tilt,
            pelvis_tilt_rate=tilt_rate,
            attitude_gain=self._attitude_gains(),
        )
        self._tick += 1
        if self._ik_cache is None or self._tick % cfg.ik_every == 0:
            yaw_error = None
            if cfg.stance_yaw_feedback > 0.0:
                yaw_error = self._stance_yaw_error(datas, r, contacts)
            ik, q_ik, qd, tau = self._whole_body(r, stab, yaw_error)
            self._ik_cache = (ik, q_ik, qd, tau, self._times.copy())
        else:  # between IK solves: extrapolate the joint targets with the IK velocities
            ik, q_ik, qd, tau, t_ik = self._ik_cache
            q_ik = q_ik + qd * (self._times - t_ik)[:, None]
        q_des = q_ik.copy()
        q_des[:, self._ankle_cols] += stab.ankle_offsets.reshape(n, 4)
        q_des[:, self._hip_cols] += stab.hip_offsets.reshape(n, 4)
        extra = self._kd * qd + self._ff_mask * tau
        ctrl = self._ctrl
        ctrl[:, self._leg_act] = q_des + extra / self._kp
        return BatchControlOutput(
            ctrl=ctrl.copy(),
            q_des=q_des,
            refs=list(self._refs),
            ref=r,
            stab=stab,
            ik=ik,
            com=com,
            com_vel=com_vel,
            contacts=contacts,
            tick_time=time.perf_counter() - tic,
        )

    def _stance_yaw_error(self, datas, r, contacts) -> _F64:
        """(N, 2) ``stance_yaw_feedback`` × (measured − planned) yaw (rad, wrapped) of each foot
        planned in contact and loaded (above the stabilizer's ``foot_damping_min_load``); 0 for
        the others."""
        cfg = self.config
        out = np.zeros((self.n, 2))
        share, min_load = cfg.stance_yaw_feedback, cfg.stabilizer.foot_damping_min_load
        on = r["contact"] & (contacts.fz > min_load)
        feet = r["feet"]
        for i, side in zip(*np.nonzero(on), strict=True):
            m = datas[i].xmat[self._feet[side]]
            d = math.atan2(m[3], m[0]) - feet[i, side, 3]
            out[i, side] = share * math.remainder(d, 2 * math.pi)
        return out

    def _whole_body(self, r, stab: BatchStabilizerOutput, yaw_error: _F64 | None):
        """IK for the plans' targets corrected by the stabilizers (and each foot's yaw by
        ``yaw_error`` (N, 2), rad); ``(ik, q (N, 12), q̇ (N, 12), τ_ff (N, 12))`` (zeros for the
        feed-forward terms that are off)."""
        n, cfg = self.n, self.config
        com_t = np.empty((n, 3))
        com_t[:, :2] = r["com_pos"] + stab.com_offset
        com_t[:, 2] = self._com_height
        feet, rate = r["feet"], r["feet_rate"]
        yaw = feet[:, :, 3] if yaw_error is None else feet[:, :, 3] + yaw_error
        rot = _rot_z(yaw)  # (N, 2, 3, 3)
        sc = self._sole_c
        c, s = rot[..., 0, 0], rot[..., 1, 0]
        off = np.empty((n, 2, 3))  # rot @ sole centre, term by term as the 3 × 3 product
        off[..., 0] = c * sc[:, 0] + -s * sc[:, 1] + 0.0 * sc[:, 2]
        off[..., 1] = s * sc[:, 0] + c * sc[:, 1] + 0.0 * sc[:, 2]
        off[..., 2] = 0.0 * sc[:, 0] + 0.0 * sc[:, 1] + 1.0 * sc[:, 2]
        sole = feet[:, :, :3].copy()
        sole[:, :, 2] += stab.foot_dz
        foot_pos = sole - off
        ik = self.ik.solve(com_t, _rot_z(r["pelvis_yaw"]), foot_pos, rot)
        q = ik.leg_qpos.copy()
        qd = np.zeros((n, 12))
        tau = np.zeros((n, 12))
        if cfg.velocity_feedforward:
            wz = rate[:, :, 3]
            foot_w = np.zeros((n, 2, 3))
            foot_w[:, :, 2] = wz
            # body-origin velocity = sole velocity − ω × (sole offset), ω = (0, 0, wz)
            cross = np.zeros((n, 2, 3))
            cross[..., 0] = -wz * off[..., 1]
            cross[..., 1] = wz * off[..., 0]
            foot_vel = rate[:, :, :3] - cross
            com_v = np.zeros((n, 3))
            com_v[:, :2] = r["com_vel"]
            pelvis_w = np.zeros((n, 3))
            pelvis_w[:, 2] = r["pelvis_yaw_rate"]
            qd = self.ik.velocities(com_v, pelvis_w, foot_vel, foot_w)
        if cfg.torque_feedforward:
            share = np.stack([stab.force_ratio, 1.0 - stab.force_ratio], axis=1)  # (N, 2)
            forces = np.zeros((n, 2, 3))
            contact = r["contact"]
            weight = share * self._mass
            forces[:, :, :2] = np.where(
                contact[:, :, None], weight[:, :, None] * r["com_acc"][:, None, :], 0.0
            )
            forces[:, :, 2] = np.where(contact, weight * cfg.gait.g, 0.0)
            points = np.zeros((n, 2, 3))
            points[:, :, :2] = stab.cop_desired
            tau = self.ff.torques(self.ik.datas, forces, points)
        return ik, q, qd, tau


#: the BatchContactMeasurement arrays a sub-batch measurement is copied into
_CONTACT_ARRAYS = (
    "force",
    "wrench_force",
    "fz",
    "cop",
    "loaded",
    "sole_centre",
    "wrench_torque",
    "total_force",
    "total_fz",
    "zmp",
    "n_contacts",
    "n_foot_contacts",
)
