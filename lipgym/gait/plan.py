"""The walking plan: footsteps → ZMP reference → bounded CoM plan (x and y), swing feet, phases.

:class:`GaitPlanner` owns the footstep sequence and its timing and rebuilds a :class:`WalkingPlan`
snapshot whenever the future changes (a new command, a step adjustment, the rolling horizon).

Timeline (placements ``p_0, p_1`` are the standing feet, ``p_0`` on the side that swings first):

- start: double support on ``[t0, t0 + start_duration]``, the ZMP moves from between the feet onto
  the first stance foot ``p_1``;
- step ``k ≥ 2``: single support ``[t_lift_k, t_land_k]`` on ``p_{k−1}`` while ``p_{k−2}`` swings
  to ``p_k``, then double support ``[t_land_k, t_land_k + double_support]`` with the ZMP
  transferring from ``p_{k−1}`` to ``p_k``;
- stop: the last footstep lands beside the other one and the ZMP moves between the feet.

The plan holds ``N = horizon_steps`` footsteps ahead and ends with a stop, so it is always a
complete, bounded walk; beyond a few steps the future only enters x_u* through ``e^{−ω τ}``.

Every (re)plan starts at a time ``t`` from a CoM state ``(x, ẋ)`` per axis and is C¹ there: the
position by ``com0 = x`` (eq. 18) and the velocity by the boundedness constraint (eq. 16/23),
solved for the amplitude ``δ`` of one ZMP basis function ``B`` — an offset of the current
support's ZMP that fades out over the next transfer (Sec. V):

    x + ẋ/ω = x_u*(t; z_nominal) + δ · x_u*(t; B).
"""

from __future__ import annotations

import bisect
import math

import numpy as np
from numpy.typing import NDArray

from lipgym.gait.cadence import check_plannable, step_timing, swing_height
from lipgym.gait.config import Command, GaitConfig
from lipgym.gait.footsteps import LEFT, Footstep, next_footstep, place, stance_path_pose
from lipgym.gait.swing import SwingTrajectory, keep_out_via
from lipgym.gait.swing_zmp import swing_zmp_term
from lipgym.gait.walking_plan import GaitReference, WalkingPlan
from lipgym.lip import BoundedCoM, PiecewisePolynomial, boundedness_constraint

__all__ = ["GaitPlanner", "GaitReference", "WalkingPlan"]

_HISTORY = 4  # placements kept behind the current stance foot


def _same_floats(a: Footstep, b: Footstep) -> bool:
    """Whether two footsteps have the same (x, y, yaw), bit for bit (signed zeros told apart)."""
    return all(
        u == v and math.copysign(1.0, u) == math.copysign(1.0, v)
        for u, v in ((a.x, b.x), (a.y, b.y), (a.yaw, b.yaw))
    )


class _FromRest:
    """A swing to build from rest (:meth:`GaitPlanner._swing_from_rest`) before it is read: the
    footstep edits that move later footsteps or their timing mark those swings, and each is built
    once, from the final footsteps, however many edits came before the plan is rebuilt."""

    __slots__ = ("depth", "height")

    def __init__(self, height: float, depth: float) -> None:
        self.height, self.depth = height, depth


class GaitPlanner:
    """Plans footsteps from a command and keeps a bounded :class:`WalkingPlan` up to date.

    Args:
        config: gait parameters.
        left, right: standing feet as (x, y, yaw) of the sole centres (m, rad).
        com_pos, com_vel: current horizontal CoM state (2,) (m, m/s).
        t0: start time (s).
        command: initial velocity command.
        first_swing: side that steps first (``LEFT``/``RIGHT``); default: the side the lateral
            command points to, else left.

    Raises:
        UnplannableCommand (a ``ConfigError``): for a ``command`` (here or in
            :meth:`set_command`) whose footsteps no step timing of ``config`` can make reach it
            (:func:`~lipgym.gait.cadence.check_plannable`): a command is never clipped silently.
    """

    def __init__(
        self,
        config: GaitConfig,
        left: NDArray[np.float64],
        right: NDArray[np.float64],
        com_pos: NDArray[np.float64],
        com_vel: NDArray[np.float64] | None = None,
        t0: float = 0.0,
        command: Command | None = None,
        first_swing: int | None = None,
    ) -> None:
        self.config = config
        self.command = command or Command()
        check_plannable(self.command, config)
        #: the step timing of ``command`` (:func:`step_timing`), kept with it
        self.timing = step_timing(self.command, config)
        self.stopping = False
        if first_swing is None:
            first_swing = LEFT if self.command.vy >= 0 else 1 - LEFT
        path = stance_path_pose(left, right)
        feet = {0: np.asarray(left, dtype=float), 1: np.asarray(right, dtype=float)}
        first = [
            Footstep(s, feet[s][0], feet[s][1], feet[s][2], path)
            for s in (first_swing, 1 - first_swing)
        ]
        self.t0 = float(t0)
        self._start_end = self.t0 + config.start_duration
        self._placements: list[Footstep] = first
        self._t_lift: list[float] = [-math.inf, -math.inf]
        self._t_land: list[float] = [-math.inf, -math.inf]
        self._swings: list[SwingTrajectory | _FromRest | None] = [None, None]
        self._transfers: list[float] = [config.double_support, config.double_support]
        self._first_index = 0
        self._z_init = np.asarray(com_pos, dtype=float)[:2].copy()
        self._extend(self.t0)
        vel = np.zeros(2) if com_vel is None else np.asarray(com_vel, dtype=float)
        self.plan = self._build(self.t0, np.asarray(com_pos, dtype=float)[:2], vel)

    # ------------------------------------------------------------------ timeline
    def _lift_time(self, k: int) -> float:
        """Lift-off time of placement ``k`` (≥ 2) from the landing of ``k − 1``."""
        if k == 2 or self._t_land[k - 1] == -math.inf:
            return self._start_end
        return self._t_land[k - 1] + self._transfers[k - 1]

    def _append(self, step: Footstep, before: tuple | None = None) -> None:
        """Add ``step`` after the last placement, with the command's step timing
        (:func:`step_timing`) and its swing (the swing ``before`` held at this index,
        ``(placements, t_lift, t_land, swings)`` of the horizon before it was regenerated,
        where it would be the same)."""
        k = len(self._placements)
        t_lift = self._lift_time(k)
        t_land = t_lift + self.timing.single_support
        c = self.config
        self._placements.append(step)
        self._t_lift.append(t_lift)
        self._t_land.append(t_land)
        self._transfers.append(c.double_support)
        sw = None if before is None else self._same_swing(k, before)
        if sw is None:
            sw = self._swing_from_rest(k, swing_height(self.command, c), c.touchdown_depth)
        self._swings.append(sw)

    def _same_swing(self, j: int, before: tuple) -> SwingTrajectory | None:
        """The swing ``before`` held for placement ``j`` if it is what :meth:`_swing_from_rest`
        would build now with the config's height and depth (its placements ``j − 2 … j`` and
        its times unchanged, bit for bit), else None."""
        placements, t_lift, t_land, swings = before
        if j >= len(swings) or swings[j] is None:
            return None
        sw, c = swings[j], self.config
        if not (
            t_lift[j] == self._t_lift[j]
            and t_land[j] == self._t_land[j]
            and sw.height == swing_height(self.command, c)
            and sw.depth == c.touchdown_depth
            and sw.t_lift == t_lift[j]  # a swing from rest, not one re-targeted mid-air
        ):
            return None
        for i in (j - 2, j - 1, j):
            a, b = placements[i], self._placements[i]
            if a is not b and not (a.side == b.side and _same_floats(a, b)):
                return None
        return sw

    def _swing_from_rest(self, j: int, height: float, depth: float) -> SwingTrajectory:
        """The swing of placement ``j`` from rest at ``p_{j−2}`` on its lift-off to rest on
        ``p_j`` at its landing, routed around the stance foot (:meth:`_routed`)."""
        sw = SwingTrajectory.between(
            self._placements[j - 2].pose,
            self._placements[j].pose,
            self._t_lift[j],
            self._t_land[j],
            height,
            depth,
        )
        return self._routed(j, sw, sw.t_lift)

    def _settle(self) -> None:
        """Build the swings the footstep edits left marked (:class:`_FromRest`)."""
        swings = self._swings
        for j, sw in enumerate(swings):
            if type(sw) is _FromRest:
                swings[j] = self._swing_from_rest(j, sw.height, sw.depth)

    def _routed(self, j: int, sw: SwingTrajectory, t: float) -> SwingTrajectory:
        """Swing ``sw`` of placement ``j`` from ``t`` on, through the corner of the stance
        foot's keep-out where its path would cross it (``keep_out_length`` > 0); unchanged
        otherwise. The via point is passed at the share of the swing time its share of the
        path length takes, at the swing's average speed."""
        c = self.config
        t0 = max(t, sw.t_lift)
        if c.keep_out_length <= 0.0 or t0 >= sw.t_land - 0.05:
            return sw
        p = sw.position(t0)
        goal = sw.target
        side = 1.0 if self._placements[j].side == LEFT else -1.0
        stance = self._placements[j - 1].pose
        via = keep_out_via(p[:2], goal[:2], stance, side, c.keep_out_length, c.keep_out_width)
        if via is None:
            return sw
        l1 = float(np.hypot(*(via - p[:2])))
        l2 = float(np.hypot(*(goal[:2] - via)))
        T = sw.t_land - t0
        share = min(max(l1 / max(l1 + l2, 1e-9), 0.15), 0.85)
        direction = (goal[:2] - via) / max(l2, 1e-9)
        speed = (l1 + l2) / T
        v_via = [speed * direction[0], speed * direction[1], (goal[2] - p[2]) / T]
        pose_via = [via[0], via[1], p[2] + share * (goal[2] - p[2])]
        return sw.through(t0, pose_via, t0 + share * T, v_via, goal)

    def _truncate(self, k: int) -> None:
        del self._placements[k:], self._t_lift[k:], self._t_land[k:], self._swings[k:]
        del self._transfers[k:]

    def _current_step(self, t: float) -> int:
        return bisect.bisect_right(self._t_lift, t) - 1

    def _extend(self, t: float) -> None:
        """Regenerate the footsteps not lifted yet at ``t`` from the command (plus a stop)."""
        self._settle()
        k = max(self._current_step(t), 1)
        before = (self._placements[:], self._t_lift[:], self._t_land[:], self._swings[:])
        self._truncate(k + 1)
        if not self.stopping:
            for _ in range(self.config.horizon_steps):
                step = next_footstep(self._placements[-1], self.command, self.config)
                self._append(step, before)
        last = self._placements[-1]
        if len(self._placements) < 3 or not self._is_stop(last):
            self._append(place(self._placements[-1].path, 1 - last.side, self.config), before)

    def _is_stop(self, step: Footstep) -> bool:
        prev = self._placements[-2]
        return len(self._placements) > 2 and step.path == prev.path

    def _trim(self, t: float) -> None:
        k = self._current_step(t)
        drop = max(0, k - _HISTORY)
        if drop:
            # keep an even count so placements[0] stays the same side as before the drop
            drop -= drop % 2
            del self._placements[:drop], self._t_lift[:drop], self._t_land[:drop]
            del self._swings[:drop], self._transfers[:drop]
            self._first_index += drop

    # ------------------------------------------------------------------ ZMP and CoM
    def _zmp_point(self, step: Footstep) -> NDArray[np.float64]:
        off = self.config.zmp_offset_x
        return np.array([step.x + off * math.cos(step.yaw), step.y + off * math.sin(step.yaw)])

    def _zmp_nominal(self) -> tuple[NDArray, NDArray, NDArray, float]:
        """ZMP levels (n, 2), transfer starts (n−1,), durations (n−1,) and the start time."""
        c = self.config
        pl, t_land = self._placements, self._t_land
        if self._first_index == 0:  # still holds the start from standing
            levels = [self._z_init]
            starts, durations, t_begin = [self.t0], [c.start_duration], self.t0
        else:  # p_0 landed before p_1: the transfer after p_1's landing
            levels = [self._zmp_point(pl[0])]
            starts, durations, t_begin = [t_land[1]], [self._transfers[1]], t_land[1]
        n = len(pl)
        for k in range(1, n - 1):
            levels.append(self._zmp_point(pl[k]))
            if k >= 2:
                starts.append(t_land[k])
                durations.append(self._transfers[k])
        levels.append(0.5 * (pl[-1].xy + pl[-2].xy))
        starts.append(t_land[-1])
        durations.append(c.stop_duration)
        return np.array(levels), np.array(starts), np.array(durations), t_begin

    def _build(self, t: float, pos: NDArray[np.float64], vel: NDArray[np.float64]) -> WalkingPlan:
        self._settle()
        c = self.config
        om = c.omega
        levels, starts, durations, t_begin = self._zmp_nominal()
        # Boundedness-correction basis: a ZMP offset from t that fades out over the transfer in
        # progress (if at least half of it is left) or else over the next one — the first one
        # starting correction_hold or more after t; held for good once no transfer is left.
        ends = starts + durations
        i = int(np.searchsorted(ends, t, side="right"))
        if i < starts.size and starts[i] < t and ends[i] - t < 0.5 * durations[i]:
            i += 1
        while c.correction_hold > 0.0 and i < starts.size - 1 and starts[i] - t < c.correction_hold:
            i += 1  # a landing this soon: the offset is held on across it, onto the next sole
        fade = None
        if i < starts.size:
            a, b = starts[i], ends[i]
            fade = (float(a), float(b))
            basis = PiecewisePolynomial.from_levels(
                [1.0, 0.0], [a], [b - a], t0=min(a, t), kind=c.transfer
            )
            if a < t:
                basis = basis.restrict(t)
        else:
            basis = PiecewisePolynomial.constant(1.0, t0=t)
        zmps, coms, swing_terms = [], [], []
        corr = np.zeros(2)
        unit = boundedness_constraint(basis, om)  # x_u*(t), eq. (16), per unit correction
        swing = swing_zmp_term(self._swings, t, c.swing_zmp_gain) if c.swing_zmp_gain else None
        for axis in (0, 1):
            nominal = PiecewisePolynomial.from_levels(
                levels[:, axis], starts, durations, t0=min(t_begin, t), kind=c.transfer
            ).restrict(t)
            # the LIP's input: the ZMP reference less the swinging leg's share (eq. 19)
            lip = nominal if swing is None else nominal - swing[axis]
            xi = pos[axis] + vel[axis] / om
            base = boundedness_constraint(lip, om)  # x_u*(t) of the nominal ZMP
            corr[axis] = (xi - base) / unit
            zmps.append(nominal + corr[axis] * basis)
            coms.append(BoundedCoM(lip + corr[axis] * basis, om, com0=float(pos[axis])))
            if swing is not None:
                swing_terms.append(BoundedCoM(swing[axis], om, xs0=0.0))
        plan = WalkingPlan(
            t_start=t,
            zmp=(zmps[0], zmps[1]),
            com=(coms[0], coms[1]),
            placements=tuple(self._placements),
            t_lift=tuple(self._t_lift),
            t_land=tuple(self._t_land),
            swings=tuple(self._swings),
            transfer_end=float(ends[-1]),
            start_end=self._start_end,
            start_duration=c.start_duration,
            double_support=c.double_support,
            transfers=tuple(self._transfers),
            correction=corr,
            first_index=self._first_index,
            correction_fade=fade,
            swing_term=(swing_terms[0], swing_terms[1]) if swing_terms else None,
        )
        return plan

    # ------------------------------------------------------------------ public API
    def reference(self, t: float) -> GaitReference:
        """The current plan's reference at ``t`` (s)."""
        return self.plan.reference(t)

    def _state_of_plan(self, t: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        sx = self.plan.com[0].state(t)
        sy = self.plan.com[1].state(t)
        return np.array([sx[0], sy[0]]), np.array([sx[1], sy[1]])

    def replan(
        self,
        t: float,
        com_pos: NDArray[np.float64] | None = None,
        com_vel: NDArray[np.float64] | None = None,
    ) -> WalkingPlan:
        """Rebuild the plan at ``t`` from a CoM state (default: the current reference's)."""
        ref_pos, ref_vel = self._state_of_plan(t)
        pos = ref_pos if com_pos is None else np.asarray(com_pos, dtype=float)[:2]
        vel = ref_vel if com_vel is None else np.asarray(com_vel, dtype=float)[:2]
        self._trim(t)
        self.plan = self._build(t, pos, vel)
        return self.plan

    def set_command(self, command: Command, t: float) -> WalkingPlan:
        """New command from ``t`` on: footsteps not lifted yet are re-planned; C¹ reference
        (:class:`~lipgym.gait.cadence.UnplannableCommand` for one it cannot plan, the plan kept)."""
        check_plannable(command, self.config)
        self.command = command
        self.timing = step_timing(command, self.config)
        self.stopping = False
        self._extend(t)
        return self.replan(t)

    def stop(self, t: float) -> WalkingPlan:
        """Stop: the next footstep not lifted yet lands beside the other foot."""
        self.stopping = True
        self._extend(t)
        return self.replan(t)

    def update(self, t: float) -> bool:
        """Keep the horizon rolling; call every tick. Returns True when the plan was rebuilt.

        The horizon is extended (and the plan rebuilt, C¹ at ``t``) whenever fewer than
        ``horizon_steps`` footsteps are left ahead of the current one.
        """
        if self.stopping:
            return False
        k = self._current_step(t)
        n_ahead = len(self._placements) - 1 - k
        if n_ahead >= self.config.horizon_steps:
            return False
        self._extend(t)
        self.replan(t)
        return True

    def land_earlier(
        self, index: int, t_land: float, t: float, double_support: float | None = None
    ) -> None:
        """Land the swinging placement ``index`` at ``t_land`` (s), sooner than planned.

        Its swing is re-timed from its state at ``t`` (:meth:`SwingTrajectory.retime`), and the
        double support after it lasts ``double_support`` (s; default: as planned); every later
        lift-off and landing comes as much sooner (the same single and double supports).
        Call :meth:`replan` after.
        """
        if not 2 <= index < len(self._placements):
            raise ValueError(f"index must be in [2, {len(self._placements)}), got {index}")
        self._settle()
        sw = self._swings[index]
        if sw is None or not self._t_lift[index] <= t < self._t_land[index]:
            raise ValueError(f"placement {index} is not in the air at t = {t}")
        if not t < t_land <= self._t_land[index]:
            raise ValueError(
                f"t_land must be in ({t}, {self._t_land[index]}] (now, planned], got {t_land}"
            )
        ds = self._transfers[index] if double_support is None else float(double_support)
        if not (math.isfinite(ds) and 0.0 < ds <= self._transfers[index]):
            raise ValueError(
                f"double_support must be in (0, {self._transfers[index]}] s, got {double_support}"
            )
        shift = t_land + ds - (self._t_land[index] + self._transfers[index])
        self._swings[index] = self._routed(index, sw.retime(t, t_land), t)
        self._t_land[index] = float(t_land)
        self._transfers[index] = ds
        self._delay(index + 1, shift)

    def _delay(self, first: int, shift: float, land_only: bool = False) -> None:
        """Move the lift-off (unless ``land_only`` for ``first``) and landing of placement
        ``first`` and every later one by ``shift`` (s), their swings to be rebuilt for the new
        times (from rest: none of them has lifted off)."""
        for j in range(first, len(self._placements)):
            if j > first or not land_only:
                self._t_lift[j] += shift
            self._t_land[j] += shift
            sw = self._swings[j]
            if sw is not None:
                self._swings[j] = _FromRest(sw.height, sw.depth)

    def set_single_support(self, index: int, duration: float, t: float) -> None:
        """Give placement ``index``, not lifted yet at ``t``, a single support of ``duration`` (s):
        it lands ``t_lift + duration`` and every later lift-off and landing moves with it (the
        same single and double supports). Call :meth:`replan` after."""
        if not 2 <= index < len(self._placements):
            raise ValueError(f"index must be in [2, {len(self._placements)}), got {index}")
        if not t < self._t_lift[index]:
            raise ValueError(f"placement {index} has lifted off by t = {t}")
        if not (math.isfinite(duration) and duration > 0.0):
            raise ValueError(f"duration must be finite and > 0 s, got {duration}")
        self._delay(index, self._t_lift[index] + float(duration) - self._t_land[index], True)

    def shift_footstep(self, index: int, dx: float, dy: float, t: float) -> None:
        """Move placement ``index`` (position in the current list) by (dx, dy) (m) at time ``t``.

        If that foot is in the air its swing is re-targeted from its state at ``t``; later
        footsteps move with it (they are placed relative to it). Call :meth:`replan` after.
        """
        if not 2 <= index < len(self._placements):
            raise ValueError(f"index must be in [2, {len(self._placements)}), got {index}")
        if t >= self._t_land[index]:
            raise ValueError("cannot move a footstep that has already landed")
        for j in range(index, len(self._placements)):
            sw = self._swings[j]
            if self._t_lift[j] <= t and type(sw) is _FromRest:  # marked before it lifted off,
                sw = self._swings[j] = self._swing_from_rest(j, sw.height, sw.depth)  # no replan
            self._placements[j] = self._placements[j].shifted(dx, dy)
            if sw is None:
                continue
            if self._t_lift[j] <= t:
                self._swings[j] = self._routed(j, sw.retarget(t, self._placements[j].pose), t)
            else:
                self._swings[j] = _FromRest(sw.height, sw.depth)
