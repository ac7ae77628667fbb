"""Online step adjustment from the boundedness constraint (eq. 16/20/23).

The measured divergent component ``ξ = x_c + ẋ_c/ω`` (eq. 20) must equal the plan's ``x_u*(t; z)``
(eq. 16) for the CoM to stay bounded. Write the ZMP as the nominal one (the footsteps as they are)
plus two of the paper's basis functions (Sec. V, eq. 21–23), per axis:

- ``δ·U(t)``: the footstep ``k`` not landed yet, and every later one with it, moved by ``δ``;
  ``U`` is the held unit step of its double support (0 before ``t_land_k``, 1 after);
- ``m·B(t)``, ``B = 1 − U``: an offset ``m`` of the ZMP on the current stance sole, held until
  that touchdown and handed over during the transfer (the "ankle strategy").

Since ``U + B = 1``, ``x_u*(t; B) = 1 − s`` and eq. 23 reads

    E = ξ_measured − x_u*(t; z_nominal) = δ · s + m · (1 − s),   s = x_u*(t; U) ≈ e^{−ω(t_land − t)}

(the paper's "the ZMP is to be determined so that (16) is satisfied for the current initial
conditions"). ``E`` counts the ZMP offset the plan already asks of the sole as used. The sole gives
at most ``|m| ≤ ankle`` per axis of the stance foot's heading frame (``ankle_x``, ``ankle_y``, a
share of the sole's half-size), so the smallest step that restores boundedness is

    m = clip(E / (1 − s), ±ankle),    δ = gain · (E − m (1 − s)) / s.

That is the dead band: while the stance sole can take the error (``|E| ≤ ankle·(1 − s)``) no
footstep moves, and changes smaller than ``deadband`` are not made either. Otherwise the footstep
moves, limited in its heading frame relative to where it was when first adjusted (forward,
backward, outward, inward; a step both long and wide is scaled into the ellipse of the forward and
outward limits) and kept ``min_foot_separation`` from the stance foot. Then the plan is rebuilt
from the measured state (:meth:`GaitPlanner.replan`): the planner solves the same constraint for
its ZMP offset on the sole, which is then exactly ``m`` (more where a limit clipped ``δ``).

When. ``s`` is the step's leverage on the DCM. At touchdown the next footstep lands a whole step
later (``s ≈ 0.03`` for the default gait: beyond the ankle band every centimetre of error asks
~30 cm of step, so a touchdown adjustment is nearly always a full-limit step). During the swing the
swinging foot lands within ``t_land − t`` (``s ≈ 0.25`` with 0.35 s left). So:

- :meth:`StepAdjuster.update`, meant to be called every control tick, re-solves the constraint
  during single support and re-targets the swinging foot in the air
  (:meth:`GaitPlanner.shift_footstep`, C² from its planned state) while at least
  ``min_swing_left`` of the swing is left; at a touchdown (``touchdown=True``) it does what
  :meth:`adjust` does;
- :meth:`StepAdjuster.adjust` is the touchdown entry (the next footstep), the one
  ``AnalyticalController`` calls today.

Settings (pushes as in ``benchmarks/bench_push.py``, 0.25 m/s): ``ankle_x`` 0.05 / ``ankle_y``
0.02 are the smallest bands that move no footstep in unpushed walking (3 seeds × 30 s, where the
error needs up to 4.4 cm / 2.2 cm of sole); ``ankle_y`` 0.01 moved about one footstep a second
unpushed, ``ankle_x`` 0.02 re-targeted ~45 times per pushed walk and survived fewer pushes.
``max_backward`` / ``max_outward`` 0.20 (were 0.10 / 0.12) and the forward–outward ellipse
survived more pushes; ``max_forward`` 0.25 fell more (steps beyond ~0.35 m are not executed well).
No better: ``min_swing_left`` 0.2 s, a penalty on low-leverage (small ``s``) steps, or leaving
the clipped remainder to the stabilizer's feedback instead of the plan.

Step timing (``step_timing``, off). Where the limits cut the step, a sooner landing gives more
leverage: ``s`` grows as ``e^{−ω(t_land − t)}`` shrinks, and so does the nominal plan's own
``x_u*(t) − p`` (``p`` the stance ZMP point) while the stance foot holds the nominal ZMP, so for a
landing ``t'`` the error is ``E' = ξ − p − (x_u*_nom(t) − p) s'/s``. The adjuster lands the
swinging foot at the latest time on a grid whose step fits (:meth:`GaitPlanner.land_earlier`),
else at the earliest allowed. On the push suite, with ``timing_lateral=False`` (only a cut along
the heading counts), it raised the forward push at 50 % survival 10.7 → 12.9 N·s; on lateral
cuts too it lost the rightward pushes (docs/walking.md).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.errors import ConfigError, check_fields
from lipgym.gait import GaitConfig, GaitPlanner
from lipgym.lip import basis_step, boundedness_constraint

__all__ = ["StepAdjustConfig", "StepAdjuster"]


@dataclass(frozen=True)
class StepAdjustConfig:
    """Online step adjustment settings.

    Attributes:
        enabled: adjust the footsteps online.
        gain: fraction of the boundedness shift ``δ`` applied.
        deadband: footstep changes smaller than this (m) are not made.
        ankle_x, ankle_y: ZMP offset (m) the adjustment may ask of the stance sole, along and
            across its heading; errors the sole can absorb this way move no footstep.
        mid_swing: re-target the swinging foot during single support (:meth:`StepAdjuster.update`).
        min_swing_left: no re-target of a swing that lands sooner than this (s).
        at_touchdown: at touchdown, move the next footstep (:meth:`StepAdjuster.adjust`).
        max_forward, max_backward, max_outward, max_inward: shift limits (m) in the moved
            footstep's heading frame, relative to where it was before its first adjustment;
            outward is away from the stance foot; (forward or backward, outward) together stay
            inside the ellipse of their limits.
        step_timing: when the step the constraint asks of the swinging foot is beyond those
            limits, land it sooner (:meth:`GaitPlanner.land_earlier`): the latest landing whose
            step fits, else the earliest allowed.
        min_time_to_land: earliest landing after now (s) that ``step_timing`` may ask.
        min_single_support: shortest single support (s) from lift-off that it may leave.
        timing_resolution: the landing times it tries are this far apart (s).
        recovery_double_support: with ``step_timing``, the double support after a landing it
            moves sooner lasts this long (s; 0: as planned, at most as planned).
        timing_lateral: a step cut across the stance foot's heading (outward, inward) also
            moves the landing sooner; False: only a cut along it (forward, backward).
    """

    enabled: bool = False
    gain: float = 1.0
    deadband: float = 0.01
    ankle_x: float = 0.05
    ankle_y: float = 0.02
    mid_swing: bool = True
    min_swing_left: float = 0.12
    at_touchdown: bool = True
    max_forward: float = 0.15
    max_backward: float = 0.20
    max_outward: float = 0.20
    max_inward: float = 0.04
    step_timing: bool = False
    min_time_to_land: float = 0.15
    min_single_support: float = 0.3
    timing_resolution: float = 0.02
    recovery_double_support: float = 0.0
    timing_lateral: bool = True

    def __post_init__(self) -> None:
        check_fields(
            self,
            (
                "gain",
                "deadband",
                "ankle_x",
                "ankle_y",
                "min_swing_left",
                "max_forward",
                "max_backward",
                "max_outward",
                "max_inward",
                "min_time_to_land",
                "min_single_support",
                "recovery_double_support",
            ),
        )
        check_fields(self, ("timing_resolution",), positive=True)


def _beyond(
    wanted: NDArray[np.float64],
    total: NDArray[np.float64],
    tol: float,
    yaw: float = 0.0,
    lateral: bool = True,
) -> bool:
    """Whether the limits cut the shift the constraint asks by more than ``tol`` (m); with
    ``lateral`` False only the cut along the heading ``yaw`` counts."""
    cut = wanted - total
    if not lateral:
        return abs(math.cos(yaw) * cut[0] + math.sin(yaw) * cut[1]) > max(tol, 1e-9)
    return float(np.hypot(*cut)) > max(tol, 1e-9)


def _rot(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


class StepAdjuster:
    """Applies :class:`StepAdjustConfig` to a :class:`GaitPlanner`.

    Attributes:
        last_shift: the last (dx, dy) applied (m, world).
        n_adjustments: number of footstep changes made.
        n_retimes: number of landings moved sooner (``step_timing``).
        shifts: ``{global placement index: total (dx, dy)}`` applied to each footstep (m, world).
    """

    def __init__(self, config: StepAdjustConfig, gait: GaitConfig) -> None:
        if config.recovery_double_support > gait.double_support:
            raise ConfigError(
                f"recovery_double_support must be in [0, {gait.double_support}] s (the gait's "
                f"double support), got {config.recovery_double_support}"
            )
        self.config = config
        self.gait = gait
        self.reset()

    def reset(self) -> None:
        """Forget every adjustment: call it with a new plan (a new episode). The footsteps'
        bases are keyed by their global placement index, which a new plan starts again."""
        self.last_shift = np.zeros(2)
        self.n_adjustments = 0
        self.n_retimes = 0
        self.shifts: dict[int, NDArray[np.float64]] = {}
        self._base: dict[int, NDArray[np.float64]] = {}

    # ------------------------------------------------------------------ the constraint
    def _sensitivity(self, t: float, t_land: float, transfer: float | None = None) -> float:
        """``s = x_u*(t; U)`` of the held unit step of the double support after ``t_land``
        (lasting ``transfer`` s, default the gait's)."""
        gait = self.gait
        ds = gait.double_support if transfer is None else transfer
        u = basis_step(t_land, ds, t0=t, kind=gait.transfer)
        return float(boundedness_constraint(u, gait.omega))

    def _zmp_point(self, x: float, y: float, yaw: float) -> NDArray[np.float64]:
        off = self.gait.zmp_offset_x
        return np.array([x + off * math.cos(yaw), y + off * math.sin(yaw)])

    def _solve(
        self,
        plan,
        idx: int,
        t: float,
        err: NDArray[np.float64],
        s: float,
        stance_yaw: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Total shift (world, m) of placement ``idx`` beyond its base from the error ``err``,
        within the limits, and the one the constraint asks before them."""
        cfg = self.config
        step = plan.placements[idx]
        gid = plan.first_index + idx
        base = self._base.get(gid, step.xy)
        current = step.xy - base
        # the error in the stance foot's heading frame: the ankle band is a box of the sole
        r_st = _rot(stance_yaw)
        e_st = r_st.T @ err
        band = np.array([cfg.ankle_x, cfg.ankle_y]) * (1.0 - s)
        excess = e_st - np.clip(e_st, -band, band)
        delta = r_st @ (cfg.gain * excess / s)
        total = wanted = current + delta
        # limits in the moved footstep's heading frame, relative to its base
        r = _rot(step.yaw)
        fwd, lat = r.T @ total
        fwd = min(max(fwd, -cfg.max_backward), cfg.max_forward)
        out_sign = 1.0 if step.side == 0 else -1.0  # left foot: outward is +y in its frame
        lat_out = min(max(out_sign * lat, -cfg.max_inward), cfg.max_outward)
        if lat_out > 0.0:
            # a long step cannot also be a wide one: (fwd, outward) inside an ellipse
            lim_f = cfg.max_forward if fwd > 0 else cfg.max_backward
            q = math.hypot(fwd / max(lim_f, 1e-9), lat_out / max(cfg.max_outward, 1e-9))
            if q > 1.0:
                fwd, lat_out = fwd / q, lat_out / q
        total = r @ np.array([fwd, out_sign * lat_out])
        # keep the feet apart: lateral distance from the stance foot >= min_foot_separation
        stance = plan.placements[idx - 1]
        r_s = _rot(stance.yaw)
        rel = r_s.T @ (base + total - stance.xy)
        need = self.gait.min_foot_separation
        if out_sign * rel[1] < need:
            rel[1] = out_sign * need
            total = r_s @ rel + stance.xy - base
        return total, wanted

    def _apply(
        self,
        planner: GaitPlanner,
        idx: int,
        total: NDArray[np.float64],
        t: float,
        com: NDArray[np.float64],
        com_vel: NDArray[np.float64],
    ) -> bool:
        plan = planner.plan
        step = plan.placements[idx]
        gid = plan.first_index + idx
        for old in [k for k in self._base if k < plan.first_index]:
            del self._base[old]  # footsteps behind the plan's history
        base = self._base.setdefault(gid, step.xy.copy())
        change = base + total - step.xy
        if float(np.hypot(*change)) < max(self.config.deadband, 1e-9):
            return False
        planner.shift_footstep(idx, float(change[0]), float(change[1]), t)
        planner.replan(t, com, com_vel)
        self.last_shift = change
        self.shifts[gid] = total.copy()
        self.n_adjustments += 1
        return True

    # ------------------------------------------------------------------ entries
    def update(
        self,
        planner: GaitPlanner,
        t: float,
        com: NDArray[np.float64],
        com_vel: NDArray[np.float64],
        touchdown: bool = False,
    ) -> bool:
        """Per control tick: re-target the swing (single support), or at ``touchdown`` the next
        footstep if ``at_touchdown``; True if the plan changed."""
        if not self.config.enabled:
            return False
        com, com_vel = np.asarray(com, dtype=float)[:2], np.asarray(com_vel, dtype=float)[:2]
        if touchdown and self.config.at_touchdown:
            return self.adjust(planner, t, com, com_vel)
        if self.config.mid_swing:
            return self._mid_swing(planner, t, com, com_vel)
        return False

    def _mid_swing(
        self, planner: GaitPlanner, t: float, com: NDArray[np.float64], com_vel: NDArray[np.float64]
    ) -> bool:
        plan = planner.plan
        idx = bisect.bisect_right(plan.t_lift, t) - 1
        if idx < 2 or idx >= len(plan.placements) - 1 or plan.swings[idx] is None:
            return False  # standing feet, or the stop step: leave it to the stabilizer
        if plan.t_land[idx] - t < self.config.min_swing_left:
            return False
        stance = plan.placements[idx - 1]
        xi = com + com_vel / self.gait.omega
        ref, s, offset, err = self._swing_error(plan, idx, t, xi)
        total, wanted = self._solve(plan, idx, t, err, s, stance.yaw)
        retimed = False
        cfg = self.config
        if cfg.step_timing and _beyond(wanted, total, cfg.deadband, stance.yaw, cfg.timing_lateral):
            p_st = self._zmp_point(stance.x, stance.y, stance.yaw)
            nominal = ref.dcm - offset * (1.0 - s) - p_st
            t_new = self._earlier_landing(plan, idx, t, xi - p_st, nominal, s, stance.yaw)
            if t_new is not None:
                ds = self.config.recovery_double_support or None
                planner.land_earlier(idx, t_new, t, ds)
                planner.replan(t, com, com_vel)
                self.n_retimes += 1
                retimed = True
                plan = planner.plan  # the rebuild may drop old footsteps: index anew
                idx = bisect.bisect_right(plan.t_lift, t) - 1
                _, s, _, err = self._swing_error(plan, idx, t, xi)
                total, _ = self._solve(plan, idx, t, err, s, stance.yaw)
        return self._apply(planner, idx, total, t, com, com_vel) or retimed

    def _swing_error(self, plan, idx: int, t: float, xi: NDArray[np.float64]):
        """``(ref, s, offset, err)`` of the swinging placement ``idx`` at ``t``: the reference,
        the leverage of its landing, the plan's ZMP offset on the stance sole and the error of
        the measured DCM ``xi`` (eq. 23; that offset counts as used)."""
        ref = plan.reference(t)
        stance = plan.placements[idx - 1]
        s = self._sensitivity(t, plan.t_land[idx], plan.transfers[idx])
        offset = ref.zmp - self._zmp_point(stance.x, stance.y, stance.yaw)
        return ref, s, offset, xi - ref.dcm + offset * (1.0 - s)

    def _earlier_landing(
        self,
        plan,
        idx: int,
        t: float,
        xi: NDArray[np.float64],
        nominal: NDArray[np.float64],
        s0: float,
        stance_yaw: float,
    ) -> float | None:
        """The latest landing of the swinging placement ``idx`` sooner than planned whose step
        fits the limits, else the earliest allowed; None if none is sooner by a grid step.

        ``xi`` is the measured DCM and ``nominal`` the nominal plan's ``x_u*(t)``, both from the
        stance ZMP point. While the stance foot holds the nominal ZMP, ``x_u*(t)`` of any later
        ZMP is ``e^{−ω(t_land − t)}`` times its value at the landing, and so is ``s``: landing
        sooner with the future unchanged (only earlier), the nominal term is ``nominal · s'/s0``
        and the error ``E' = xi − nominal · s'/s0`` (eq. 16 and 23). The landings are tried
        with the planned double support after them (a shorter ``recovery_double_support`` is
        applied after the choice; the step is then solved again with it)."""
        cfg = self.config
        t_land = plan.t_land[idx]
        earliest = max(t + cfg.min_time_to_land, plan.t_lift[idx] + cfg.min_single_support)
        candidate = t_land - cfg.timing_resolution
        best = None
        while candidate >= earliest - 1e-9:
            s = self._sensitivity(t, candidate, plan.transfers[idx])
            total, wanted = self._solve(plan, idx, t, xi - nominal * (s / s0), s, stance_yaw)
            best = candidate
            if not _beyond(wanted, total, cfg.deadband, stance_yaw, cfg.timing_lateral):
                break
            candidate -= cfg.timing_resolution
        return best

    def shift_for(
        self, planner: GaitPlanner, t: float, com: NDArray[np.float64], com_vel: NDArray[np.float64]
    ) -> tuple[int, NDArray[np.float64]] | None:
        """At touchdown: the placement to move and its (dx, dy) (m), or None (nothing to do)."""
        plan = planner.plan
        idx = next((i for i in range(2, len(plan.placements)) if plan.t_lift[i] > t), None)
        if idx is None or idx >= len(plan.placements) - 1:
            return None  # stopping: leave it to the stabilizer
        ref = plan.reference(t)
        s = self._sensitivity(t, plan.t_land[idx], plan.transfers[idx])
        err = com + com_vel / self.gait.omega - ref.dcm
        stance = plan.placements[idx - 1]
        total, _ = self._solve(plan, idx, t, err, s, stance.yaw)
        gid = plan.first_index + idx
        change = self._base.get(gid, plan.placements[idx].xy) + total - plan.placements[idx].xy
        if float(np.hypot(*change)) < max(self.config.deadband, 1e-9):
            return None
        return idx, change

    def adjust(
        self, planner: GaitPlanner, t: float, com: NDArray[np.float64], com_vel: NDArray[np.float64]
    ) -> bool:
        """At touchdown: shift the next footstep, rebuild the plan from the measured state."""
        if not self.config.at_touchdown:
            self.last_shift = np.zeros(2)
            return False
        com, com_vel = np.asarray(com, dtype=float)[:2], np.asarray(com_vel, dtype=float)[:2]
        found = self.shift_for(planner, t, com, com_vel)
        if found is None:
            self.last_shift = np.zeros(2)
            return False
        idx, change = found
        plan = planner.plan
        step = plan.placements[idx]
        base = self._base.setdefault(plan.first_index + idx, step.xy.copy())
        return self._apply(planner, idx, step.xy + change - base, t, com, com_vel)
