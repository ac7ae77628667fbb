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

from dataclasses import dataclass
from types import SimpleNamespace

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control.batch_controller import (
    BatchAnalyticalController,
    pelvis_tilt_batch,
    stack_references,
)
from lipgym.control.controller_config import ControllerConfig
from lipgym.control.ik import IKResult
from lipgym.control.recovery import RecoveryStepper
from lipgym.control.sensors import BatchContactMeasurement, ContactMeasurement
from lipgym.control.stabilizer import StabilizerOutput
from lipgym.control.step_adjust import StepAdjuster
from lipgym.gait import Command, GaitPlanner, GaitReference
from lipgym.robots import LoadedRobot

__all__ = ["AnalyticalController", "ControlOutput", "ControllerConfig"]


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


def pelvis_tilt(data: mujoco.MjData, qadr: int, dadr: int) -> tuple[NDArray, NDArray]:
    """Pelvis (roll, pitch) (rad) w.r.t. gravity in the pelvis frame, and their rates (rad/s):
    :func:`~lipgym.control.batch_controller.pelvis_tilt_batch` of one."""
    tilt, rate = pelvis_tilt_batch([data], qadr, dadr)
    return tilt[0], rate[0]


class AnalyticalController:
    """Plan → stabilizer → whole-body IK → joint targets, for one robot: robot ``index`` of a
    :class:`~lipgym.control.batch_controller.BatchAnalyticalController` (its own batch of one
    by default), so a single robot and a batch of them run one implementation.

    Args:
        robot: the loaded robot (its model's gains are the spec's).
        config: controller settings (ignored when ``batch`` is given: the batch's).
        batch: the batch this robot is one of (default: a new batch of one).
        index: the robot's index in ``batch``.

    Call :meth:`reset` at the start of an episode, then :meth:`step` every ``control_dt``.
    """

    def __init__(
        self,
        robot: LoadedRobot,
        config: ControllerConfig | None = None,
        batch: BatchAnalyticalController | None = None,
        index: int = 0,
    ) -> None:
        if batch is None:
            batch = BatchAnalyticalController(robot, config, 1)
        if not 0 <= index < batch.n:
            raise ValueError(f"index must be in [0, {batch.n}), got {index}")
        self.batch = batch
        self.index = index
        self.robot = robot
        self.config = batch.config
        self.substeps = batch.substeps
        self.contacts = ContactMeasurement()
        self._obs_contacts = ContactMeasurement()

    @property
    def planner(self) -> GaitPlanner | None:
        """This robot's gait planner (``None`` before :meth:`reset`)."""
        return self.batch.planners[self.index]

    @property
    def adjuster(self) -> StepAdjuster:
        """This robot's online step adjustment."""
        return self.batch.adjusters[self.index]

    @property
    def recovery(self) -> RecoveryStepper:
        """This robot's recovery stepping."""
        return self.batch.recoveries[self.index]

    @property
    def t0(self) -> float:
        """Simulation time (s) of the plan's t = 0."""
        return float(self.batch.t0[self.index])

    # ------------------------------------------------------------------ episode
    def reset(self, data: mujoco.MjData, command: Command | None = None) -> None:
        """Start walking from the current (standing) state of ``data`` with ``command``."""
        self.batch.reset(self.index, data, command)

    def set_command(self, command: Command, data: mujoco.MjData) -> None:
        """Change the velocity command from now on (C¹ CoM reference)."""
        self._require().set_command(command, self.time(data))

    def stop(self, data: mujoco.MjData) -> None:
        """Stop walking: the feet come side by side and the CoM settles between them."""
        self._require().stop(self.time(data))

    def time(self, data: mujoco.MjData) -> float:
        """Plan time (s) of ``data``."""
        return float(data.time) - float(self.batch.t0[self.index])

    def _require(self) -> GaitPlanner:
        return self.batch.planner(self.index)

    def _alone(self) -> None:
        if self.batch.n != 1:
            raise RuntimeError(
                "this robot is one of a batch: step the batch "
                "(BatchAnalyticalController.step), not one of its robots"
            )

    # ------------------------------------------------------------------ tick
    def _stance_yaw_error(
        self, data: mujoco.MjData, ref: GaitReference, contacts: ContactMeasurement
    ) -> NDArray[np.float64]:
        """(2,) ``stance_yaw_feedback`` × (measured − planned) yaw (rad, wrapped) of each foot
        planned in contact and loaded; 0 for the others (the batch's, for this robot)."""
        self._alone()
        r = stack_references([ref])
        fz = SimpleNamespace(fz=np.asarray(contacts.fz)[None])
        return self.batch._stance_yaw_error([data], r, fz)[0]

    def observe(
        self, data: mujoco.MjData
    ) -> tuple[GaitReference, ContactMeasurement, NDArray, NDArray]:
        """The plan reference and the measurements at ``data.time``, without advancing anything.

        Returns ``(ref, contacts, com (3,), com_vel (3,))``; ``contacts`` is a fresh measurement.
        """
        model = self.robot.model
        (ref,), batch_contacts, com, com_vel = self.batch.observe([self.index], [model], [data])
        contacts = _single(batch_contacts, self._obs_contacts)
        return ref, contacts, com[0].copy(), com_vel[0].copy()

    def step(
        self, data: mujoco.MjData, zmp_offset: NDArray[np.float64] | None = None
    ) -> ControlOutput:
        """One control tick at ``data.time``: returns the actuator controls and references.

        ``zmp_offset`` (2,) (m, world) shifts the ZMP the stabilizer aims at (a plan-space
        residual); the DCM reference is the plan's, so the CoM reference stays the bounded one.
        """
        self._alone()
        offsets = None if zmp_offset is None else np.asarray(zmp_offset, dtype=float)[None]
        out = self.batch.step([self.robot.model], [data], offsets)
        stab = out.stab
        ref = out.refs[0]
        assert ref is not None
        return ControlOutput(
            ctrl=out.ctrl[0],
            q_des=out.q_des[0],
            ref=ref,
            stab=StabilizerOutput(
                zmp_desired=stab.zmp_desired[0],
                cop_desired=stab.cop_desired[0],
                force_ratio=float(stab.force_ratio[0]),
                com_offset=stab.com_offset[0],
                foot_dz=stab.foot_dz[0],
                ankle_offsets=stab.ankle_offsets[0],
                hip_offsets=stab.hip_offsets[0],
            ),
            ik=IKResult.from_batch(out.ik, 0),
            com=out.com[0].copy(),
            com_vel=out.com_vel[0].copy(),
            contacts=_single(out.contacts, self.contacts),
            tick_time=out.tick_time,
        )


def _single(batch: BatchContactMeasurement, out: ContactMeasurement) -> ContactMeasurement:
    """Row 0 of a batch measurement copied into the single-robot ``out``."""
    for name in ("force", "wrench_force", "fz", "cop", "loaded", "sole_centre", "wrench_torque"):
        getattr(out, name)[...] = getattr(batch, name)[0]
    out.total_force[...] = batch.total_force[0]
    out.zmp[...] = batch.zmp[0]
    out.n_foot_contacts[...] = batch.n_foot_contacts[0]
    out.total_fz = float(batch.total_fz[0])
    out.n_contacts = int(batch.n_contacts[0])
    out.non_foot_contact = bool(batch.non_foot_contact[0])
    return out
