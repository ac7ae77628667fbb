"""A walking plan snapshot and the reference sampled from it (what :class:`GaitPlanner` builds).

:class:`WalkingPlan` holds the footsteps, their lift-off and landing times, the swing
trajectories, the ZMP reference and the bounded CoM plan (x and y, eq. 16/18) of one (re)plan;
:meth:`WalkingPlan.reference` samples it at a time ``t`` (s, plan time) into a
:class:`GaitReference`. World frame, SI units.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from lipgym.gait.footsteps import Footstep
from lipgym.gait.swing import SwingTrajectory
from lipgym.lip import BoundedCoM, PiecewisePolynomial

__all__ = ["GaitReference", "WalkingPlan"]


@dataclass
class GaitReference:
    """Everything the controller needs from the plan at one instant (world frame, SI units).

    Attributes:
        t: time (s).
        com_pos, com_vel, com_acc: horizontal CoM reference (2,) (m, m/s, m/s²).
        dcm: divergent component ``x_u*`` (2,) (m).
        zmp: ZMP reference (2,) (m).
        feet: (2, 4) sole-centre pose per foot (left, right): x, y, z (m), yaw (rad).
        feet_rate: (2, 4) their time derivatives.
        contact: (2,) planned contact per foot.
        phase: ``"start"``, ``"single"``, ``"double"`` or ``"stand"``.
        phase_progress: fraction of the current phase elapsed, in [0, 1].
        swing_side: 0 (left), 1 (right) or -1 (none).
        pelvis_yaw, pelvis_yaw_rate: heading reference (rad, rad/s).
        next_footsteps: (2, 3) the next two landings (x, y, yaw); repeats the last when stopping.
    """

    t: float
    com_pos: NDArray[np.float64]
    com_vel: NDArray[np.float64]
    com_acc: NDArray[np.float64]
    dcm: NDArray[np.float64]
    zmp: NDArray[np.float64]
    feet: NDArray[np.float64]
    feet_rate: NDArray[np.float64]
    contact: NDArray[np.bool_]
    phase: str
    phase_progress: float
    swing_side: int
    pelvis_yaw: float
    pelvis_yaw_rate: float
    next_footsteps: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class WalkingPlan:
    """An immutable plan from ``t_start`` on; query it with :meth:`reference`.

    Attributes:
        t_start: start of this plan (s).
        zmp: (x, y) ZMP references (m), from ``t_start``.
        com: (x, y) bounded CoM plans.
        placements: footsteps in order (see the module docstring).
        t_lift, t_land: per placement (``-inf`` for the standing feet).
        swings: per placement (``None`` for the standing feet).
        transfer_end: end of the final transfer (s): standing after it.
        start_end, start_duration: end and duration of the start from standing (s).
        double_support: nominal double-support duration (s).
        transfers: per placement, the double support after its landing (s): ``double_support``
            unless :meth:`GaitPlanner.land_earlier` shortened it.
        correction: δ per axis (m) of the boundedness correction at ``t_start``.
        correction_fade: the transfer ``(start, end)`` (s) over which that correction (a ZMP
            offset of the support at ``t_start``) fades out; None: it is held for good.
        first_index: global index of ``placements[0]``.
        swing_term: per axis, the bounded response to the swinging leg's ZMP term the CoM
            plan compensates (:mod:`lipgym.gait.swing_zmp`); None without it.
    """

    t_start: float
    zmp: tuple[PiecewisePolynomial, PiecewisePolynomial]
    com: tuple[BoundedCoM, BoundedCoM]
    placements: tuple[Footstep, ...]
    t_lift: tuple[float, ...]
    t_land: tuple[float, ...]
    swings: tuple[SwingTrajectory | None, ...]
    transfer_end: float
    start_end: float
    start_duration: float
    double_support: float
    transfers: tuple[float, ...]
    correction: NDArray[np.float64] = field(default_factory=lambda: np.zeros(2))
    first_index: int = 0
    correction_fade: tuple[float, float] | None = None
    swing_term: tuple[BoundedCoM, BoundedCoM] | None = None

    def swing_divergent(self, t: float) -> NDArray[np.float64]:
        """(2,) the divergent component (m) of the swinging leg's ZMP term at ``t``: what the
        plan's ``x_u*`` is below that of its footsteps' ZMP alone (zeros without the term)."""
        if self.swing_term is None:
            return np.zeros(2)
        return np.array(
            [float(self.swing_term[0].divergent(t)), float(self.swing_term[1].divergent(t))]
        )

    def _step_at(self, t: float) -> int:
        """Index of the last placement lifted at or before ``t`` (the current step), ≥ 1."""
        return bisect.bisect_right(self.t_lift, t) - 1

    def stride_phase(self, t: float) -> float:
        """Phase in [0, 1) of the stride at ``t``: [0, 0.5) while the first-swinging side's step
        runs (its swing plus the double support after it), [0.5, 1) for the other side's; 0
        before the first lift-off and after the last landing."""
        k = self._step_at(t)
        if k < 2 or t >= self.transfer_end:
            return 0.0
        dur = self.t_lift[k + 1] - self.t_lift[k] if k + 1 < len(self.t_lift) else None
        if dur is None:
            dur = self.transfer_end - self.t_lift[k]
        frac = min(max((t - self.t_lift[k]) / dur, 0.0), 1.0 - 1e-9)
        half = 0.0 if k % 2 == 0 else 0.5  # placements alternate, [0] on the first side
        return half + 0.5 * frac

    def reference(self, t: float) -> GaitReference:
        """The gait reference at time ``t ≥ t_start`` (s)."""
        cx, cy = self.com
        px, vx, ax = cx.state(t)
        py, vy, ay = cy.state(t)
        om = cx.omega
        feet = np.zeros((2, 4))
        rate = np.zeros((2, 4))
        contact = np.ones(2, dtype=bool)
        k = self._step_at(t)
        swing_side = -1
        phase, progress = "double", 0.0
        # latest placement of each side at or before the current step
        for side in (0, 1):
            j = k if self.placements[k].side == side else k - 1
            sw = self.swings[j]
            if sw is not None and t < self.t_land[j]:
                pose, vel = sw.evaluate(t)
                feet[side], rate[side] = pose, vel
                contact[side] = False
                swing_side = side
                phase = "single"
                progress = (t - self.t_lift[j]) / (self.t_land[j] - self.t_lift[j])
            else:
                f = self.placements[j]
                feet[side] = (f.x, f.y, 0.0, f.yaw)
        if phase != "single":
            if t < self.start_end:
                phase = "start"
                progress = 1.0 - (self.start_end - t) / self.start_duration
            elif t >= self.transfer_end:
                phase, progress = "stand", 1.0
            else:
                t_land = self.t_land[k]
                last = k == len(self.placements) - 1
                end = self.transfer_end if last else t_land + self.transfers[k]
                progress = (t - t_land) / (end - t_land)
        yaw = math.atan2(
            math.sin(feet[0, 3]) + math.sin(feet[1, 3]), math.cos(feet[0, 3]) + math.cos(feet[1, 3])
        )
        ahead = [i for i in range(k, len(self.placements)) if self.t_land[i] > t][:2]
        if not ahead:
            ahead = [len(self.placements) - 1]
        nxt = np.array([self.placements[i].pose for i in (ahead + ahead)[:2]])
        return GaitReference(
            t=t,
            com_pos=np.array([px, py]),
            com_vel=np.array([vx, vy]),
            com_acc=np.array([ax, ay]),
            dcm=np.array([px + vx / om, py + vy / om]),
            zmp=np.array([self.zmp[0](t), self.zmp[1](t)]),
            feet=feet,
            feet_rate=rate,
            contact=contact,
            phase=phase,
            phase_progress=min(max(progress, 0.0), 1.0),
            swing_side=swing_side,
            pelvis_yaw=yaw,
            pelvis_yaw_rate=0.5 * (rate[0, 3] + rate[1, 3]),
            next_footsteps=nxt,
        )
