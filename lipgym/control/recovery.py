"""Recovery stepping: where and when the next two footsteps land, from the measured DCM.

Every control tick the walking plan must satisfy the paper's boundedness constraint (eq. 16) at
the measured state: the measured divergent component ``ξ = x_c + ẋ_c/ω`` (eq. 20) equals the
plan's ``x_u*(t)``. With the ZMP on the footholds (a held level per footstep ``z_j``, a smooth
transfer of duration ``d_j`` after its landing ``T_j``), eq. 16 is a sum of the paper's step basis
functions (Sec. V, eq. 21–23):

    x_u*(t) = z_c + Σ_{j > c} (z_j − z_{j−1}) s_j(t),     s_j(t) = x_u*(t; U(· − T_j)),

``z_c`` the current support and ``s_j`` the boundedness value of the held unit step of landing
``j``. Before the transfer ``s_j = σ(d_j) e^{−ω(T_j − t)}``, ``σ(d)`` the value at its start, so
a landing moved by ``Δ`` (every later one with it) scales its term and every later one by
``e^{−ωΔ}``, in closed form.

The choice. Let ``f`` be the first footstep still free (the swinging foot, or the next to lift
when the swing is about to land or in double support). Free are its position shift ``u_f``
(moving every later footstep with it), the shift ``u_{f+1}`` of the one after (and every later
one), the ZMP offset ``m`` held on the current sole until the next transfer (the ankle band
``|m| ≤ ankle``), and the timing: landing ``f`` sooner by ``Δ_f ≤ 0`` and the single support of
``f + 1`` shorter by ``Δ_{f+1} ≤ 0``. Eq. 16 at the measured ``ξ`` is linear in the shifts,

    m (1 − s'_{c+1}) + u_f s'_f + u_{f+1} s'_{f+1} = ξ − z_fixed − (z_f − z_{f−1}) s'_f − A'_{f+1}

(primes: after the timing change; ``z_fixed`` the terms of landings already fixed, ``A_{f+1}``
everything from landing ``f + 1`` on), per axis of the heading frame of the foot ``f`` steps
past. For each timing on a grid, the smallest weighted shifts within the bounds (kinematic reach
of each step relative to the foot before it, no foot crossing, the swinging foot's reachable
distance in the time left, the ankle band) solve it — a quadratic program with one equality and
box bounds, solved exactly by clipping; what the bounds cannot cover is the residual
(:func:`~lipgym.control.step_basis.min_norm_box`). The timing with the least
``residual_weight·r² + Σ u² + timing_weight·Δ²`` wins;
the nominal timing is kept while it leaves no residual. The plan is then rebuilt from the
measured state (:meth:`GaitPlanner.replan`: eq. 16–18), so the reference the stabilizer and the
reward see is the bounded solution through the chosen footsteps. The footsteps after ``f + 1``
keep their nominal increments, and the next rolling-horizon extension places them from the
command again: the walk returns to the command within two steps.

Landings in line and across (``cross_over``, off by default; on in the ``cross-over`` preset).
The bounds of ``u_f`` are a union of boxes: the one on the foot's own side (at least
``min_width`` out) and, ahead of and behind the foot stepped past by at least
``cross_clearance``, two that reach in to ``cross_width`` (negative: across its line), where the
G1's legs clear each other (docs/walking.md). Each box is solved as above; the cheapest
candidate over boxes and timings wins. The planner routes the swing around the stance leg
(:func:`~lipgym.gait.swing.keep_out_via`, the gait's ``keep_out_length``).

Stop and stand (``stop_and_stand``, off by default). Where walking on leaves eq. 16 unmet by
more than ``stop_residual``, the same solve is run for a stop: ``f + 1`` lands beside ``f`` and
the ZMP then moves to between the two feet over ``stop_duration`` (the planner's own stop, no
commanded footstep after it), so ``f + 1``'s shift moves the last ZMP level by half as much.
The cheaper of the two (a stop costs ``stop_cost`` more) is taken; once stopped, the recovery
keeps choosing the last two landings the same way, and the robot stands.

Two steps of lookahead matter because the DCM diverges by ``e^{ω T}`` per step (≈ 25× for the
classic 0.8 s step, ≈ 7× for the registered 0.49 s one): an error left after the first recovery
step asks that much more of the second, so the first step's place and time are chosen knowing
what the second can still do.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.control.recovery_config import RecoveryConfig
from lipgym.control.step_basis import min_norm_box, transfer_value
from lipgym.gait import GaitConfig, GaitPlanner
from lipgym.gait.cadence import is_fast
from lipgym.gait.footsteps import place

__all__ = ["RecoveryConfig", "RecoveryDecision", "RecoveryStepper"]


def _fade_landing(plan, t: float, k: int, hold: float = 0.0) -> int:
    """The landing whose transfer a plan rebuilt at ``t`` fades its ZMP offset over: the one in
    progress while at least half of it is left, else the next, and no sooner than ``hold`` s
    from ``t`` (the gait's ``correction_hold``; :meth:`GaitPlanner._build`); ``k`` is the
    current step."""
    left = plan.t_land[k] + plan.transfers[k] - t
    j = k + 1 if t >= plan.t_land[k] and left < 0.5 * plan.transfers[k] else k
    while hold > 0.0 and j + 1 < len(plan.t_land) and plan.t_land[j] - t < hold:
        j += 1
    return j


def _rot(yaw: float) -> NDArray[np.float64]:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@dataclass
class RecoveryDecision:
    """One change the recovery made (plan time ``t``; footstep indices global)."""

    t: float
    index: int  # the first free footstep's global placement index
    shifts: NDArray[np.float64]  # (2, 2) world (dx, dy) of footsteps index, index + 1 (m)
    sooner: NDArray[np.float64]  # (2,) its landing and the next one's single support (s, ≤ 0)
    residual: NDArray[np.float64]  # (2,) eq. 16 left unmet after it (m, world)
    stop: bool = False  # it ends the walk: index + 1 lands beside index, then the robot stands


class RecoveryStepper:
    """Applies :class:`RecoveryConfig` to a :class:`GaitPlanner`, once per control tick.

    Attributes:
        decisions: every change made this episode (:class:`RecoveryDecision`).
        n_retimes: number of changes that moved a landing sooner.
    """

    def __init__(self, config: RecoveryConfig, gait: GaitConfig) -> None:
        self.config = config
        self.gait = gait
        self.reset()

    def reset(self) -> None:
        """Forget the episode's decisions (call with a new plan)."""
        self.decisions: list[RecoveryDecision] = []
        self.n_retimes = 0

    def _zmp_point(self, step) -> NDArray[np.float64]:
        off = self.gait.zmp_offset_x
        return np.array([step.x + off * math.cos(step.yaw), step.y + off * math.sin(step.yaw)])

    def _quiet(self, plan, t: float, k: int, f: int, xi, dcm_ref, om: float) -> bool:
        """Whether the nominal choice changes nothing, from the plan's own ``x_u*`` (``dcm_ref``)
        and two basis values: the sole's band absorbs the error, or the footstep change it asks
        is below the dead band (the cheap test run every tick before the full solve)."""
        cfg, gait = self.config, self.gait
        fade = plan.correction_fade
        held = 1.0
        if fade is not None:
            held = 1.0 - transfer_value(t - fade[0], fade[1] - fade[0], om, gait.transfer)
        c, s_ = math.cos(plan.placements[f - 1].yaw), math.sin(plan.placements[f - 1].yaw)
        ex = xi[0] - dcm_ref[0] + plan.correction[0] * held  # x_u* without the plan's offset
        ey = xi[1] - dcm_ref[1] + plan.correction[1] * held
        ex, ey = c * ex + s_ * ey, -s_ * ex + c * ey
        j = _fade_landing(plan, t, k, gait.correction_hold)
        lever = 1.0 - transfer_value(t - plan.t_land[j], plan.transfers[j], om, gait.transfer)
        over = max(abs(ex) - cfg.ankle_x * lever, abs(ey) - cfg.ankle_y * lever, 0.0)
        if f != k:
            return over < cfg.double_support_trigger
        s_f = transfer_value(t - plan.t_land[f], plan.transfers[f], om, gait.transfer)
        return over < cfg.deadband * s_f

    def update(
        self,
        planner: GaitPlanner,
        t: float,
        com: NDArray[np.float64],
        com_vel: NDArray[np.float64],
        dcm_ref: NDArray[np.float64] | None = None,
    ) -> bool:
        """Re-choose the next two footsteps and their timing at plan time ``t`` (s) from the
        measured CoM state (m, m/s, world); True if the plan changed (it is then rebuilt from
        that state). ``dcm_ref``: the current plan's ``x_u*`` at ``t`` if the caller has it."""
        cfg, gait = self.config, self.gait
        if not cfg.enabled or (planner.stopping and not cfg.stop_and_stand):
            return False
        plan = planner.plan
        om = gait.omega
        n = len(plan.placements)
        k = bisect.bisect_right(plan.t_lift, t) - 1  # the current step
        if k < 2 or t >= plan.transfer_end:
            return False  # the start from standing, or standing
        in_air = t < plan.t_land[k]
        f = k if in_air and plan.t_land[k] - t >= cfg.min_swing_left else k + 1
        stopped = planner.stopping  # then only the swinging foot and the one beside it move
        if stopped and not (f == k and f + 1 == n - 1):
            return False
        if not stopped and f + 1 >= n - 1:
            return False  # the stop: its last footstep stays beside the other
        com = np.asarray(com, dtype=float)[:2]
        xi = com + np.asarray(com_vel, dtype=float)[:2] / om
        if dcm_ref is None:
            dcm_ref = plan.reference(t).dcm
        if self._quiet(plan, t, k, f, xi, dcm_ref, om):
            return False
        # eq. 16 on the footsteps' ZMP alone: the plan's x_u* lies below it by the swinging
        # leg's share (gait.swing_zmp_gain), so the measured ξ is compared with it raised by that
        xi = xi + plan.swing_divergent(t)
        pl = plan.placements
        z = [self._zmp_point(p) for p in pl]
        # s_j of every landing after the current support c = k − 1
        s = {
            j: transfer_value(t - plan.t_land[j], plan.transfers[j], om, gait.transfer)
            for j in range(k, n)
        }
        z_fixed = z[k - 1] + sum(((z[j] - z[j - 1]) * s[j] for j in range(k, f)), np.zeros(2))
        term_f = z[f] - z[f - 1]
        tail = sum(((z[j] - z[j - 1]) * s[j] for j in range(f + 1, n)), np.zeros(2))
        # the timing grid: Δ_f (landing f sooner) and Δ_{f+1} (f + 1's single support shorter)
        res = cfg.timing_resolution
        if f == k:  # in the air: the landing itself
            earliest = max(t + cfg.min_time_to_land, plan.t_lift[f] + cfg.min_single_support)
        else:
            earliest = max(plan.t_lift[f] + cfg.min_single_support, t + cfg.min_time_to_land)
        room_f = max(plan.t_land[f] - earliest, 0.0) if cfg.retime else 0.0
        room_g = (
            max(plan.t_land[f + 1] - plan.t_lift[f + 1] - cfg.min_single_support, 0.0)
            if cfg.retime
            else 0.0
        )
        d_f = -res * np.arange(math.floor(room_f / res + 1e-9) + 1)
        d_g = -res * np.arange(math.floor(room_g / res + 1e-9) + 1)
        # frame of the foot f steps past
        ref_step = pl[f - 1]
        r = _rot(ref_step.yaw)
        out_f = 1.0 if pl[f].side == 0 else -1.0
        rel_f = r.T @ (pl[f].xy - ref_step.xy)
        ahead, behind = cfg.reach_forward, cfg.reach_backward
        margin = cfg.reach_margin
        if cfg.fast_reach_margin is not None and is_fast(planner.command, gait):
            margin = cfg.fast_reach_margin
        if margin > 0.0:  # room beyond the commanded step (m)
            advance = planner.command.vx * planner.timing.duration
            ahead = max(ahead, advance + margin)
            behind = max(behind, -advance + margin)
        box = np.array([[-behind, cfg.min_width], [ahead, cfg.max_width]])
        lo_f = np.array([box[0, 0], box[0, 1] if out_f > 0 else -box[1, 1]]) - rel_f
        hi_f = np.array([box[1, 0], box[1, 1] if out_f > 0 else -box[0, 1]]) - rel_f
        regions = [(lo_f, hi_f)]
        if cfg.cross_over:  # in line with (or across) the foot stepped past, ahead or behind
            inner = (
                (cfg.cross_width, cfg.max_width)
                if out_f > 0
                else (-cfg.max_width, -cfg.cross_width)
            )
            for x_lo, x_hi in (
                (cfg.cross_clearance, ahead),
                (-behind, -cfg.cross_clearance),
            ):
                regions.append(
                    (np.array([x_lo, inner[0]]) - rel_f, np.array([x_hi, inner[1]]) - rel_f)
                )

        def next_bounds(target: NDArray[np.float64]) -> tuple[NDArray, NDArray]:
            """Bounds on the shift of the landing after ``f`` (planned at ``target``, world),
            within reach of ``f`` on its own side (none without ``next_step``)."""
            if not cfg.next_step:
                return np.zeros(2), np.zeros(2)
            rel = r.T @ (target - pl[f].xy)
            lo_g = np.array([box[0, 0], -box[1, 1] if out_f > 0 else box[0, 1]]) - rel
            hi_g = np.array([box[1, 0], -box[0, 1] if out_f > 0 else box[1, 1]]) - rel
            return lo_g, hi_g

        lo_g, hi_g = next_bounds(pl[f + 1].xy)
        # candidates (C,): Δ_f × Δ_g
        df, dg = np.meshgrid(d_f, d_g, indexing="ij")
        n_timing = df.size
        df, dg = np.tile(df.ravel(), len(regions)), np.tile(dg.ravel(), len(regions))
        g1 = np.exp(-om * df)  # s'_f / s_f
        g2 = np.exp(-om * (df + dg))  # s'_{f+1} / s_{f+1}, and the tail's
        s_f = s[f] * g1
        s_g = s[f + 1] * g2
        j_fade = _fade_landing(plan, t, k, gait.correction_hold)
        if j_fade < f:
            lever_m = np.full_like(s_f, 1.0 - s[j_fade])
        elif j_fade == f:
            lever_m = 1.0 - s_f
        else:
            lever_m = 1.0 - s[j_fade] * g2
        err = xi[None, :] - z_fixed - term_f[None, :] * s_f[:, None] - tail[None, :] * g2[:, None]
        e_loc = err @ r  # (C, 2) in the frame: (R^T e) per row
        lever = np.stack(
            [lever_m, s_f, np.maximum(s_g, 1e-12)], axis=-1
        )  # (C, 3), the same on both axes
        lever = np.broadcast_to(lever[:, None, :], (len(df), 2, 3))
        ankle = np.array([cfg.ankle_x, cfg.ankle_y])
        lo = np.empty((len(df), 2, 3))
        hi = np.empty((len(df), 2, 3))
        lo[:, :, 0], hi[:, :, 0] = -ankle, ankle
        for i, (lo_r, hi_r) in enumerate(regions):  # candidates: region-major
            lo[i * n_timing : (i + 1) * n_timing, :, 1] = lo_r
            hi[i * n_timing : (i + 1) * n_timing, :, 1] = hi_r
        lo[:, :, 2], hi[:, :, 2] = lo_g, hi_g
        if f == k:  # the swinging foot reaches only so far in the time it has left
            foot = plan.swings[f].evaluate(t)[0][:2]
            reach = cfg.swing_speed * np.maximum(plan.t_land[f] + df - t, 1e-3)
            to_target = r.T @ (pl[f].xy - foot)
            lo[:, :, 1] = np.maximum(lo[:, :, 1], -reach[:, None] - to_target)
            hi[:, :, 1] = np.minimum(hi[:, :, 1], reach[:, None] - to_target)
            hi[:, :, 1] = np.maximum(hi[:, :, 1], lo[:, :, 1])
        weight = np.array([1e-4, 1.0, cfg.next_step_weight])

        def solve(e_loc, lever, lo, hi, nominal=None):
            """(shifts, residuals, best candidate, its cost): the nominal timing first
            (candidate 0; ``nominal``: its solution), re-timed only where it leaves eq. 16
            unmet."""
            if nominal is None:
                nominal = min_norm_box(e_loc[:1], lever[:1], lo[:1], hi[:1], weight)
            v, resid = nominal
            if len(df) > 1 and float(np.abs(resid).max()) > cfg.residual_tolerance:
                v, resid = min_norm_box(e_loc, lever, lo, hi, weight)
            cost = (
                cfg.residual_weight * (resid**2).sum(axis=-1)
                + (v[:, :, 1] ** 2).sum(axis=-1)
                + cfg.next_step_weight * (v[:, :, 2] ** 2).sum(axis=-1)
                + cfg.timing_weight * (df[: len(v)] ** 2 + dg[: len(v)] ** 2)
            )
            i = int(np.argmin(cost))
            return v, resid, i, float(cost[i])

        # the DCM error the sole's band leaves (m, per axis), at the nominal timing
        v0, r0 = min_norm_box(e_loc[:1], lever[:1], lo[:1], hi[:1], weight)
        excess = float(np.abs(e_loc[0] - lever[0, :, 0] * v0[0, :, 0]).max())
        if f != k and excess < cfg.double_support_trigger:
            return False  # double support: the stabilizer's ZMP takes small errors
        stop = False
        if stopped:
            v = resid = None
            best, cost = 0, math.inf
        else:
            v, resid, best, cost = solve(e_loc, lever, lo, hi, (v0, r0))
        if (
            cfg.stop_and_stand
            and f == k
            and (stopped or float(np.abs(resid[best]).max()) > cfg.stop_residual)
        ):
            # the stop: f + 1 lands beside f (where the planner's stop puts it), then the ZMP
            # moves to between the feet over stop_duration; no commanded footstep after it
            if stopped:
                p_stop, t_stop = pl[f + 1].xy, plan.t_land[f + 1]
            else:
                p_stop = place(pl[f].path, 1 - pl[f].side, gait).xy
                t_stop = plan.t_land[f] + plan.transfers[f] + planner.timing.single_support
            s_stop = transfer_value(t - t_stop, gait.stop_duration, om, gait.transfer) * g2
            mid = 0.5 * (pl[f].xy + p_stop)
            err_s = xi[None, :] - z_fixed - term_f[None, :] * s_f[:, None]
            err_s = err_s - (mid - z[f])[None, :] * s_stop[:, None]
            lever_s = np.array(lever)
            lever_s[:, :, 2] = np.maximum(0.5 * s_stop, 1e-12)[:, None]  # u_g moves mid by half
            lo_s, hi_s = lo.copy(), hi.copy()
            lo_s[:, :, 2], hi_s[:, :, 2] = next_bounds(p_stop)
            vs, rs, bs, cs = solve(err_s @ r, lever_s, lo_s, hi_s)
            if stopped or cs + cfg.stop_cost < cost:
                v, resid, best, stop = vs, rs, bs, True
        u_f, u_g = r @ v[best, :, 1], r @ v[best, :, 2]
        sooner_f, sooner_g = float(df[best]), float(dg[best])
        moved = max(float(np.hypot(*u_f)), float(np.hypot(*u_g))) >= max(cfg.deadband, 1e-9)
        if not moved and sooner_f == 0.0 and sooner_g == 0.0 and not (stop and not stopped):
            return False
        gid = plan.first_index + f
        if stop and not stopped:
            planner.stop(t)  # f + 1 becomes the footstep beside f; the plan's tail is dropped
            drop = planner.plan.first_index - plan.first_index  # its replan trims the history
            f, k = f - drop, k - drop
        now = planner.plan  # after a stop: its footsteps and their timing
        if sooner_f < 0.0:
            if f == k:
                planner.land_earlier(f, now.t_land[f] + sooner_f, t)
            else:
                planner.set_single_support(f, now.t_land[f] - now.t_lift[f] + sooner_f, t)
        if sooner_g < 0.0:
            ss = now.t_land[f + 1] - now.t_lift[f + 1] + sooner_g
            planner.set_single_support(f + 1, ss, t)
        if moved:
            planner.shift_footstep(f, float(u_f[0]), float(u_f[1]), t)
            if cfg.next_step and float(np.hypot(*u_g)) > 1e-6:
                planner.shift_footstep(f + 1, float(u_g[0]), float(u_g[1]), t)
        planner.replan(t, com, np.asarray(com_vel, dtype=float)[:2])
        self.decisions.append(
            RecoveryDecision(
                t=t,
                index=gid,
                shifts=np.array([u_f, u_g]),
                sooner=np.array([sooner_f, sooner_g]),
                residual=r @ resid[best],
                stop=stop,
            )
        )
        if sooner_f < 0.0 or sooner_g < 0.0:
            self.n_retimes += 1
        return True
