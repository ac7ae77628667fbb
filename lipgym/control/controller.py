"""The analytical walking controller (the plan-only baseline).

Each control tick: the gait plan's references (bounded CoM in x and y, ZMP, feet) → the
stabilizer (DCM feedback, ZMP distribution, foot damping, force difference, CoM admittance,
pelvis attitude) → whole-body IK → joint position targets with velocity and gravity torque
feed-forward for the position actuators:

    ctrl = q_des + (k_d q̇_des + τ_ff) / k_p,

which with a MuJoCo ``position`` actuator of gain ``k_p`` and joint damping ``k_d`` gives the
torque ``k_p (q_des − q) + k_d (q̇_des − q̇) + τ_ff``.

Online step adjustment (a flag, off by default: it raises push recovery but makes walks with a
combined lateral/turning command fall, see docs/walking.md): every tick of single support the
boundedness constraint
(eq. 16/23) is re-solved from the measured CoM state for the landing point of the swinging foot
(see :mod:`lipgym.control.step_adjust`), and the plan is rebuilt from the measured state.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control.feedforward import StaticFeedforward
from lipgym.control.ik import IKConfig, IKResult, WholeBodyIK
from lipgym.control.recovery import RecoveryConfig, RecoveryStepper
from lipgym.control.sensors import ContactMeasurement, com_state, measure_contacts
from lipgym.control.stabilizer import Stabilizer, StabilizerConfig, StabilizerOutput
from lipgym.control.step_adjust import StepAdjustConfig, StepAdjuster
from lipgym.errors import ConfigError
from lipgym.gait import Command, GaitConfig, GaitPlanner, GaitReference
from lipgym.robots import LoadedRobot

__all__ = ["AnalyticalController", "ControlOutput", "ControllerConfig"]


@dataclass(frozen=True)
class ControllerConfig:
    """Everything the analytical controller is made of.

    Attributes:
        gait: gait timing and geometry.
        stabilizer: stabilizer gains.
        ik: whole-body IK settings.
        step_adjust: online step adjustment settings.
        recovery: recovery stepping settings (:mod:`lipgym.control.recovery`).
        control_dt: control period (s); a multiple of the physics time step.
        ik_every: solve the whole-body IK every this many ticks; in between, the joint targets
            are extrapolated with the IK velocities (the stabilizer runs every tick).
        velocity_feedforward: add ``k_d q̇_des`` from the IK task velocities.
        torque_feedforward: add static inverse-dynamics torques on hips and knees.
        stance_yaw_feedback: share (in [0, 1]) of a loaded foot's measured yaw error that the
            whole-body IK takes as that foot's yaw target: the IK otherwise solves the plan's
            poses alone, so a stance foot that slipped in yaw turns the whole robot with it
            and the error stays for good; with 1 the hips turn the pelvis and the next landing
            back onto the plan's heading. 0: the plan's yaws.
    """

    gait: GaitConfig = field(default_factory=GaitConfig)
    stabilizer: StabilizerConfig = field(default_factory=StabilizerConfig)
    ik: IKConfig = field(default_factory=IKConfig)
    step_adjust: StepAdjustConfig = field(default_factory=StepAdjustConfig)
    recovery: RecoveryConfig = field(default_factory=RecoveryConfig)
    control_dt: float = 0.01
    ik_every: int = 1
    velocity_feedforward: bool = True
    torque_feedforward: bool = True
    stance_yaw_feedback: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.stance_yaw_feedback) and 0 <= self.stance_yaw_feedback <= 1):
            raise ConfigError(
                f"stance_yaw_feedback must be in [0, 1], got {self.stance_yaw_feedback}"
            )
        if not (math.isfinite(self.control_dt) and 0 < self.control_dt <= 0.1):
            raise ConfigError(f"control_dt must be in (0, 0.1] s, got {self.control_dt}")
        if not (isinstance(self.ik_every, int) and 1 <= self.ik_every <= 10):
            raise ConfigError(f"ik_every must be an int in [1, 10], got {self.ik_every}")


@dataclass
class ControlOutput:
    """What one tick produced: actuator controls and the internal references."""

    ctrl: NDArray[np.float64]  # (nu,)
    q_des: NDArray[np.float64]  # (12,) leg joint targets (rad), before the feed-forward terms
    ref: GaitReference
    stab: StabilizerOutput
    ik: IKResult
    com: NDArray[np.float64]  # (3,) measured CoM (m)
    com_vel: NDArray[np.float64]  # (3,) measured CoM velocity (m/s)
    contacts: ContactMeasurement
    tick_time: float  # wall time of this tick (s)


def _rot_z(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def pelvis_tilt(data: mujoco.MjData, qadr: int, dadr: int) -> tuple[NDArray, NDArray]:
    """Pelvis (roll, pitch) (rad) w.r.t. gravity in the pelvis frame, and their rates (rad/s)."""
    q = data.qpos[qadr + 3 : qadr + 7]
    w, x, y, z = q.tolist()
    # third row of the rotation matrix: world z expressed in the pelvis frame
    gx = 2 * (x * z - w * y)
    gy = 2 * (y * z + w * x)
    gz = 1 - 2 * (x * x + y * y)
    tilt = np.array([math.atan2(gy, gz), math.atan2(-gx, gz)])
    rate = np.array(data.qvel[dadr + 3 : dadr + 5])  # body-frame angular velocity x, y
    return tilt, rate


class AnalyticalController:
    """Plan → stabilizer → whole-body IK → joint targets, for one robot.

    Args:
        robot: the loaded robot (its model's gains are the spec's).
        config: controller settings.

    Call :meth:`reset` at the start of an episode, then :meth:`step` every ``control_dt``.
    """

    def __init__(self, robot: LoadedRobot, config: ControllerConfig | None = None) -> None:
        self.robot = robot
        self.config = ControllerConfig() if config is None else config
        model = robot.model
        n_sub = self.config.control_dt / model.opt.timestep
        if abs(n_sub - round(n_sub)) > 1e-6:
            raise ConfigError(
                f"control_dt ({self.config.control_dt}) must be a multiple of the physics "
                f"timestep ({model.opt.timestep})"
            )
        self.substeps = round(n_sub)
        self.ik = WholeBodyIK(robot, self.config.ik)
        self.ff = StaticFeedforward(robot)
        half = np.mean([leg.sole.half_size for leg in robot.legs], axis=0)
        self.stabilizer = Stabilizer(self.config.stabilizer, half, self.config.control_dt)
        self.adjuster = StepAdjuster(self.config.step_adjust, self.config.gait)
        self.recovery = RecoveryStepper(self.config.recovery, self.config.gait)
        self.contacts = ContactMeasurement()
        self._obs_contacts = ContactMeasurement()
        self._cache: tuple | None = None
        self._ik_cache: tuple | None = None
        self._tick = -1
        spec = robot.spec
        self._kp = np.tile(np.asarray(spec.leg_kp), 2)
        self._kd = np.tile(np.asarray(spec.leg_kd), 2)
        self._ff_mask = np.tile(np.array([1.0, 1.0, 1.0, 1.0, 0.0, 0.0]), 2)
        self._leg_act = robot.leg_actuator_ids
        root = int(model.body_jntadr[robot.pelvis_id])
        self._qadr = int(model.jnt_qposadr[root])
        self._dadr = int(model.jnt_dofadr[root])
        self._sole_c = np.array([leg.sole.centre for leg in robot.legs])
        self._mass = robot.mass
        self.planner: GaitPlanner | None = None
        self.t0 = 0.0
        self._ctrl = robot.crouch_ctrl.copy()
        self._was_contact = [True, True]

    # ------------------------------------------------------------------ episode
    def reset(self, data: mujoco.MjData, command: Command | None = None) -> None:
        """Start walking from the current (standing) state of ``data`` with ``command``."""
        model = self.robot.model
        mujoco.mj_forward(model, data)
        self.t0 = float(data.time)
        com, com_vel = com_state(model, data, self.robot)
        feet = []
        for leg in self.robot.legs:
            sole = leg.sole.to_world(data.xpos[leg.foot_body_id], data.xmat[leg.foot_body_id])
            r = data.xmat[leg.foot_body_id].reshape(3, 3)
            feet.append(np.array([sole[0], sole[1], math.atan2(r[1, 0], r[0, 0])]))
        self.planner = GaitPlanner(
            self.config.gait, feet[0], feet[1], com[:2], com_vel[:2], t0=0.0, command=command
        )
        self.stabilizer.reset()
        self.adjuster.reset()
        self.recovery.reset()
        self._cache = None
        self._ik_cache = None
        self._tick = -1
        self.ik.reset(np.array(data.qpos))
        self._was_contact = [True, True]
        self._com_height = float(com[2])

    def set_command(self, command: Command, data: mujoco.MjData) -> None:
        """Change the velocity command from now on (C¹ CoM reference)."""
        self._require().set_command(command, self.time(data))

    def stop(self, data: mujoco.MjData) -> None:
        """Stop walking: the feet come side by side and the CoM settles between them."""
        self._require().stop(self.time(data))

    def time(self, data: mujoco.MjData) -> float:
        """Plan time (s) of ``data``."""
        return float(data.time) - self.t0

    def _require(self) -> GaitPlanner:
        if self.planner is None:
            raise RuntimeError("call reset() before using the controller")
        return self.planner

    # ------------------------------------------------------------------ tick
    def _whole_body(
        self,
        ref: GaitReference,
        stab: StabilizerOutput,
        planner: GaitPlanner,
        yaw_error: NDArray[np.float64] | None = None,
    ):
        """IK for the plan's targets corrected by the stabilizer (and each foot's yaw by
        ``yaw_error`` (2,), rad); returns ``(ik, q (12,), q̇ (12,), τ_ff (12,))`` (zeros for
        the feed-forward terms that are off)."""
        com_t = np.array([*(ref.com_pos + stab.com_offset), self._com_height])
        foot_pos = np.zeros((2, 3))
        foot_rot = np.zeros((2, 3, 3))
        foot_vel = np.zeros((2, 3))
        foot_w = np.zeros((2, 3))
        for i in (0, 1):
            rot = _rot_z(ref.feet[i, 3] + (0.0 if yaw_error is None else yaw_error[i]))
            off = rot @ self._sole_c[i]
            sole = ref.feet[i, :3].copy()
            sole[2] += stab.foot_dz[i]
            foot_pos[i] = sole - off
            foot_rot[i] = rot
            wz = foot_w[i, 2] = ref.feet_rate[i, 3]
            # body-origin velocity = sole velocity − ω × (sole offset), ω = (0, 0, wz)
            foot_vel[i] = ref.feet_rate[i, :3] - np.array([-wz * off[1], wz * off[0], 0.0])
        ik = self.ik.solve(com_t, _rot_z(ref.pelvis_yaw), foot_pos, foot_rot)
        q = ik.leg_qpos.copy()
        qd = np.zeros(12)
        tau = np.zeros(12)
        if self.config.velocity_feedforward:
            qd = self.ik.velocities(
                np.array([*ref.com_vel, 0.0]),
                np.array([0.0, 0.0, ref.pelvis_yaw_rate]),
                foot_vel,
                foot_w,
            )
        if self.config.torque_feedforward:
            forces = np.zeros((2, 3))
            points = np.zeros((2, 3))
            share = (stab.force_ratio, 1.0 - stab.force_ratio)
            for i in (0, 1):
                if ref.contact[i]:
                    forces[i, :2] = share[i] * self._mass * ref.com_acc
                    forces[i, 2] = share[i] * self._mass * planner.config.g
                points[i, :2] = stab.cop_desired[i]
            tau = self.ff.torques(self.ik.data, forces, points)
        return ik, q, qd, tau

    def _stance_yaw_error(
        self, data: mujoco.MjData, ref: GaitReference, contacts: ContactMeasurement
    ) -> NDArray[np.float64]:
        """(2,) ``stance_yaw_feedback`` × (measured − planned) yaw (rad, wrapped) of each foot
        planned in contact and loaded (above the stabilizer's ``foot_damping_min_load``); 0 for
        the others."""
        out = np.zeros(2)
        min_load = self.config.stabilizer.foot_damping_min_load
        for i, leg in enumerate(self.robot.legs):
            if ref.contact[i] and contacts.fz[i] > min_load:
                m = data.xmat[leg.foot_body_id]
                d = math.atan2(m[3], m[0]) - ref.feet[i, 3]
                out[i] = self.config.stance_yaw_feedback * math.remainder(d, 2 * math.pi)
        return out

    def observe(
        self, data: mujoco.MjData
    ) -> tuple[GaitReference, ContactMeasurement, NDArray, NDArray]:
        """The plan reference and the measurements at ``data.time``, without advancing anything.

        Returns ``(ref, contacts, com (3,), com_vel (3,))``; ``contacts`` is a fresh measurement.
        """
        planner = self._require()
        model, robot = self.robot.model, self.robot
        contacts = measure_contacts(model, data, robot, out=self._obs_contacts)
        com, com_vel = com_state(model, data, robot)
        ref = planner.reference(self.time(data))
        # the next step() at the same instant reuses these (nothing moved in between)
        self._cache = (float(data.time), planner.plan, ref, contacts, com, com_vel)
        return ref, contacts, com, com_vel

    def step(
        self, data: mujoco.MjData, zmp_offset: NDArray[np.float64] | None = None
    ) -> ControlOutput:
        """One control tick at ``data.time``: returns the actuator controls and references.

        ``zmp_offset`` (2,) (m, world) shifts the ZMP the stabilizer aims at (a plan-space
        residual); the DCM reference is the plan's, so the CoM reference stays the bounded one.
        """
        tic = time.perf_counter()
        planner = self._require()
        model, robot = self.robot.model, self.robot
        t = self.time(data)
        planner.update(t)
        cache, self._cache = self._cache, None
        if cache is not None and cache[0] == float(data.time) and cache[1] is planner.plan:
            ref, contacts, com, com_vel = cache[2:]
        else:
            contacts = measure_contacts(model, data, robot, out=self.contacts)
            com, com_vel = com_state(model, data, robot)
            ref = planner.reference(t)
        # touchdown events: online step adjustment from the measured state
        now = ref.contact.tolist()
        was = self._was_contact
        touchdown = (now[0] and not was[0]) or (now[1] and not was[1])
        self._was_contact = now
        if self.config.step_adjust.enabled and self.adjuster.update(
            planner, t, com[:2], com_vel[:2], touchdown=touchdown
        ):
            ref = planner.reference(t)
        if self.config.recovery.enabled and self.recovery.update(planner, t, com, com_vel, ref.dcm):
            ref = planner.reference(t)
        tilt, tilt_rate = pelvis_tilt(data, self._qadr, self._dadr)
        omega = planner.config.omega
        soles = contacts.sole_centre
        stab = self.stabilizer.step(
            omega=omega,
            zmp_ref=ref.zmp if zmp_offset is None else ref.zmp + zmp_offset,
            dcm_ref=ref.dcm,
            com=com,
            com_vel=com_vel,
            contact_plan=ref.contact,
            sole_centres=soles,
            foot_yaws=ref.feet[:, 3],
            foot_fz=contacts.fz,
            foot_force=contacts.wrench_force,
            foot_torque=contacts.wrench_torque,
            zmp_measured=contacts.zmp,
            pelvis_tilt=tilt,
            pelvis_tilt_rate=tilt_rate,
        )
        self._tick += 1
        if self._ik_cache is None or self._tick % self.config.ik_every == 0:
            yaw_error = None
            if self.config.stance_yaw_feedback > 0.0:
                yaw_error = self._stance_yaw_error(data, ref, contacts)
            ik, q_ik, qd, tau = self._whole_body(ref, stab, planner, yaw_error)
            self._ik_cache = (ik, q_ik, qd, tau, t)
        else:  # between IK solves: extrapolate the joint targets with the IK velocities
            ik, q_ik, qd, tau, t_ik = self._ik_cache
            q_ik = q_ik + qd * (t - t_ik)
        q_des = q_ik.copy()
        for i in (0, 1):
            q_des[6 * i + 4] += stab.ankle_offsets[i, 0]
            q_des[6 * i + 5] += stab.ankle_offsets[i, 1]
            q_des[6 * i + 0] += stab.hip_offsets[i, 0]
            q_des[6 * i + 1] += stab.hip_offsets[i, 1]
        extra = self._kd * qd + self._ff_mask * tau
        ctrl = self._ctrl
        ctrl[self._leg_act] = q_des + extra / self._kp
        return ControlOutput(
            ctrl=ctrl.copy(),
            q_des=q_des,
            ref=ref,
            stab=stab,
            ik=ik,
            com=com,
            com_vel=com_vel,
            contacts=contacts,
            tick_time=time.perf_counter() - tic,
        )
