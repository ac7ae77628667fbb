"""Gait layer: footsteps, ZMP reference, swing feet, start/stop, C¹ replanning."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from lipgym.gait import LEFT, RIGHT, Command, GaitConfig, GaitPlanner, SwingTrajectory
from lipgym.gait.footsteps import Footstep, PathPose, next_footstep

CFG = GaitConfig()
LEFT_FOOT = np.array([0.035, 0.1, 0.0])
RIGHT_FOOT = np.array([0.035, -0.1, 0.0])


def planner(command: Command | None = None, **kw):
    command = Command(0.25) if command is None else command
    return GaitPlanner(CFG, LEFT_FOOT, RIGHT_FOOT, np.array([0.035, 0.0]), command=command, **kw)


def walk(gp, t_end, dt=0.01, on_tick=None, t_start=0.0):
    """Advance the planner like a controller would; yield references."""
    t = t_start
    while t <= t_end:
        if on_tick:
            on_tick(gp, t)
        old = gp.plan
        if gp.update(t):
            for axis in (0, 1):  # C¹ at every rolling-horizon rebuild
                a, b = old.com[axis].state(t), gp.plan.com[axis].state(t)
                assert abs(a[0] - b[0]) < 1e-12 and abs(a[1] - b[1]) < 1e-9
        yield gp.reference(t)
        t = round(t + dt, 10)


def test_forward_footsteps():
    prev = Footstep(RIGHT, 0.0, -0.1, 0.0, PathPose(0.0, 0.0, 0.0), advance=0.2)
    step = next_footstep(prev, Command(0.25), CFG)
    assert step.side == LEFT
    assert step.x == pytest.approx(0.25 * CFG.step_duration)
    assert step.y == pytest.approx(CFG.step_width / 2)
    fast = [prev]
    for _ in range(8):
        fast.append(next_footstep(fast[-1], Command(5.0), CFG))
    advances = [f.advance for f in fast]
    # accelerates by at most max_step_change per step, up to the longest step
    assert np.all(np.diff(advances) <= CFG.max_step_change + 1e-12)
    assert advances[-1] == pytest.approx(CFG.max_step_forward)
    stand = Footstep(RIGHT, 0.0, -0.1, 0.0, PathPose(0.0, 0.0, 0.0))
    first = next_footstep(stand, Command(0.5), CFG)
    assert first.x == pytest.approx(CFG.max_step_change)  # a start from standing ramps up
    back = Footstep(RIGHT, 0.0, -0.1, 0.0, PathPose(0.0, 0.0, 0.0), advance=-0.1)
    assert next_footstep(back, Command(-5.0), CFG).x == pytest.approx(-CFG.max_step_backward)


def test_lateral_and_turning_keep_feet_apart():
    gp = planner(Command(0.0, 0.07, 0.0))  # 0.112 m per stride: within max_step_lateral
    gp_turn = planner(Command(0.1, 0.0, 0.4))
    for g in (gp, gp_turn):
        steps = g.plan.placements
        for a, b in itertools.pairwise(steps[1:]):
            c, s = math.cos(a.yaw), math.sin(a.yaw)
            lateral = -s * (b.x - a.x) + c * (b.y - a.y)
            sign = 1 if b.side == LEFT else -1
            assert sign * lateral >= CFG.min_foot_separation - 1e-12
    yaws = [p.yaw for p in gp_turn.plan.placements[2:-1]]
    assert np.allclose(np.diff(yaws), 0.4 * CFG.step_duration)
    ys = [p.y for p in gp.plan.placements]
    assert ys[-1] > ys[0]  # moved left


def test_zmp_under_stance_sole_in_single_support():
    gp = planner()
    seen_single = 0
    for ref in walk(gp, 6.0):
        if ref.phase == "single":
            seen_single += 1
            stance = 1 - ref.swing_side
            np.testing.assert_allclose(ref.zmp, ref.feet[stance, :2], atol=1e-12)
            assert ref.contact[stance] and not ref.contact[ref.swing_side]
        elif ref.phase == "double":
            # between the two soles: on the segment joining them
            a, b = ref.feet[0, :2], ref.feet[1, :2]
            d = b - a
            s = np.dot(ref.zmp - a, d) / np.dot(d, d)
            assert -1e-9 <= s <= 1 + 1e-9
            e = ref.zmp - a
            assert abs(d[0] * e[1] - d[1] * e[0]) / np.linalg.norm(d) < 1e-9
    assert seen_single > 100


def test_start_from_standing_and_stop_to_standing():
    gp = planner()
    ref0 = gp.reference(0.0)
    np.testing.assert_allclose(ref0.com_pos, [0.035, 0.0], atol=1e-15)
    np.testing.assert_allclose(ref0.com_vel, 0.0, atol=1e-12)
    assert ref0.phase == "start"
    refs = list(walk(gp, 14.0, on_tick=lambda g, t: t >= 8.0 and not g.stopping and g.stop(t)))
    last = refs[-1]
    assert last.phase == "stand"
    mid = 0.5 * (last.feet[0, :2] + last.feet[1, :2])
    np.testing.assert_allclose(last.com_pos, mid, atol=1e-4)
    np.testing.assert_allclose(last.com_vel, 0.0, atol=1e-3)
    np.testing.assert_allclose(last.feet[0, 3], last.feet[1, 3])
    assert mid[0] > 1.5  # it did walk


def test_swing_is_smooth_with_zero_velocity_at_contact():
    sw = SwingTrajectory.between([0, 0.1, 0], [0.4, 0.12, 0.2], 1.0, 1.6, height=0.05)
    for t in (1.0, 1.6):
        pose, rate = sw.evaluate(t)
        assert pose[2] == pytest.approx(0.0, abs=1e-15)
        np.testing.assert_allclose(rate, 0.0, atol=1e-12)
    assert sw.evaluate(1.3)[0][2] == pytest.approx(0.05)
    np.testing.assert_allclose(sw.evaluate(1.6)[0][[0, 1, 3]], [0.4, 0.12, 0.2], atol=1e-12)
    moved = sw.retarget(1.25, [0.5, 0.1, 0.1])
    for t in (1.25, 1.2500001):
        np.testing.assert_allclose(moved.evaluate(t)[0], sw.evaluate(t)[0], atol=1e-6)
    np.testing.assert_allclose(moved.evaluate(1.25)[1], sw.evaluate(1.25)[1], atol=1e-9)
    np.testing.assert_allclose(moved.evaluate(1.6)[0][[0, 1, 3]], [0.5, 0.1, 0.1], atol=1e-12)


@pytest.mark.parametrize("depth", [0.0, 0.01])
def test_swing_retimed_mid_air_is_c2_and_lands_at_rest(depth):
    sw = SwingTrajectory.between([0, 0.1, 0], [0.4, 0.12, 0.2], 1.0, 1.6, 0.05, depth)
    early = sw.retime(1.2, 1.4)
    assert (early.t_lift, early.t_land) == (1.2, 1.4)
    eps = 1e-6  # position, velocity and acceleration at the re-timing instant
    p0, v0 = sw.evaluate(1.2)
    q0, w0 = early.evaluate(1.2)
    np.testing.assert_allclose(q0, p0, atol=1e-12)
    np.testing.assert_allclose(w0, v0, atol=1e-9)
    acc_old = (sw.evaluate(1.2 + eps)[1] - sw.evaluate(1.2 - eps)[1]) / (2 * eps)
    acc_new = (early.evaluate(1.2 + eps)[1] - v0) / eps
    np.testing.assert_allclose(acc_new, acc_old, atol=1e-3)
    pose, rate = early.evaluate(1.4)
    np.testing.assert_allclose(pose, [0.4, 0.12, -depth, 0.2], atol=1e-12)
    np.testing.assert_allclose(rate, 0.0, atol=1e-12)
    # it is over at 1.4: later times hold the landing, and a retarget keeps the new timing
    np.testing.assert_allclose(early.evaluate(1.5)[0], pose, atol=1e-12)
    moved = early.retarget(1.3, [0.45, 0.1, 0.2])
    np.testing.assert_allclose(moved.evaluate(1.3)[0], early.evaluate(1.3)[0], atol=1e-12)
    np.testing.assert_allclose(moved.evaluate(1.4)[0], [0.45, 0.1, -depth, 0.2], atol=1e-12)
    with pytest.raises(ValueError, match="t must be in"):
        sw.retime(1.7, 1.8)
    with pytest.raises(ValueError, match="t_land must be > t"):
        sw.retime(1.3, 1.3)


def test_land_earlier_moves_every_later_step_as_much_sooner():
    gp = planner()
    t = 2.0  # the right foot swings 1.6–2.2
    list(walk(gp, t))
    gp.replan(t)
    k = gp.plan._step_at(t)
    lift, land = gp.plan.t_lift, gp.plan.t_land
    assert lift[k] < t < land[k]
    gp.land_earlier(k, t + 0.1, t)
    plan = gp.replan(t)
    shift = t + 0.1 - land[k]
    assert plan.t_land[k] == pytest.approx(t + 0.1)
    np.testing.assert_allclose(np.array(plan.t_lift[k + 1 :]), np.array(lift[k + 1 :]) + shift)
    np.testing.assert_allclose(np.array(plan.t_land[k + 1 :]), np.array(land[k + 1 :]) + shift)
    # the swing lands then, the ZMP transfer starts then, and the walk goes on from there
    assert not plan.reference(t + 0.09).contact.all()
    ref = plan.reference(t + 0.1)
    assert ref.contact.all() and ref.phase == "double"
    refs = list(walk(gp, 6.0, t_start=t))
    assert refs[-1].com_pos[0] > refs[0].com_pos[0] + 0.5
    # a shorter double support after it: the next lift-off comes that much sooner again
    gp3 = planner()
    list(walk(gp3, t))
    gp3.land_earlier(k, t + 0.1, t, double_support=0.05)
    plan3 = gp3.replan(t)
    assert plan3.transfers[k] == 0.05
    assert plan3.t_lift[k + 1] == pytest.approx(t + 0.15)
    np.testing.assert_allclose(
        np.array(plan3.t_land[k + 1 :]), np.array(land[k + 1 :]) + shift - 0.15, atol=1e-12
    )
    assert plan3.reference(t + 0.12).phase == "double"
    assert plan3.reference(t + 0.16).phase == "single"
    with pytest.raises(ValueError, match="double_support must be in"):
        gp3.land_earlier(k + 1, t + 0.3, t + 0.2, double_support=0.5)
    with pytest.raises(ValueError, match="not in the air"):
        gp.land_earlier(len(gp.plan.placements) - 1, 6.1, 6.0)
    gp2 = planner()
    list(walk(gp2, t))
    with pytest.raises(ValueError, match="t_land must be in"):
        gp2.land_earlier(k, land[k] + 0.1, t)


@pytest.mark.parametrize("t_change", [1.1, 1.45, 2.37, 3.0])
def test_new_command_replans_c1(t_change):
    gp = planner()
    list(walk(gp, t_change - 0.01))
    before = [gp.plan.com[a].state(t_change) for a in (0, 1)]
    gp.set_command(Command(0.1, 0.05, 0.2), t_change)
    after = [gp.plan.com[a].state(t_change) for a in (0, 1)]
    for b, a in zip(before, after, strict=True):
        assert a[0] == pytest.approx(b[0], abs=1e-12)
        assert a[1] == pytest.approx(b[1], abs=1e-9)
    assert np.max(np.abs(gp.plan.correction)) < 0.05  # a small ZMP offset restores C¹
    refs = list(walk(gp, 8.0, t_start=t_change))
    assert abs(refs[-1].pelvis_yaw) > 0.5  # the new command (turning) is followed


def test_step_shift_moves_next_footstep_and_replans_from_state():
    gp = planner()
    t = 1.0  # in the first single support (left swings)
    list(walk(gp, t))
    k = 2
    before = gp.plan.placements[k].xy
    gp.shift_footstep(k, 0.05, 0.03, t)
    pos, vel = np.array([0.05, -0.07]), np.array([0.1, 0.05])
    plan = gp.replan(t, pos, vel)
    np.testing.assert_allclose(plan.placements[k].xy, before + [0.05, 0.03])
    ref = plan.reference(t)
    np.testing.assert_allclose(ref.com_pos, pos, atol=1e-12)
    np.testing.assert_allclose(ref.com_vel, vel, atol=1e-9)
    land = plan.reference(plan.t_land[k])
    np.testing.assert_allclose(land.feet[LEFT, :2], before + [0.05, 0.03], atol=1e-9)
    with pytest.raises(ValueError, match="index"):
        gp.shift_footstep(0, 0.0, 0.0, t)


def test_bad_config():
    with pytest.raises(ValueError, match="single_support"):
        GaitConfig(single_support=0.0)
    with pytest.raises(ValueError, match="transfer"):
        GaitConfig(transfer="septic")
    with pytest.raises(ValueError, match="vx"):
        Command(vx=float("nan"))


def test_lateral_speed_and_turning_rate_ramp_by_the_change_limits():
    cfg = dataclasses.replace(CFG, max_lateral_change=0.1, max_turn_change=0.2)
    steps = [Footstep(RIGHT, 0.0, -0.1, 0.0, PathPose(0.0, 0.0, 0.0))]
    for _ in range(4):
        steps.append(next_footstep(steps[-1], Command(0.0, 0.2, 0.5), cfg))
    assert [round(s.lateral, 12) for s in steps[1:]] == [0.1, 0.2, 0.2, 0.2]
    assert [round(s.turn, 12) for s in steps[1:]] == [0.2, 0.4, 0.5, 0.5]
    yaws = np.diff([s.yaw for s in steps])
    want = np.minimum(np.array([0.2, 0.4, 0.5, 0.5]) * cfg.step_duration, cfg.max_step_yaw)
    assert np.allclose(yaws, want)
    # a reversal passes through the limits step by step, and a stop keeps them
    back = [steps[-1]]
    for _ in range(3):
        back.append(next_footstep(back[-1], Command(0.0, -0.05, -0.2), cfg))
    assert [round(s.lateral, 12) for s in back[1:]] == [0.1, 0.0, -0.05]
    assert [round(s.turn, 12) for s in back[1:]] == [0.3, 0.1, -0.1]
    # without limits the command applies at once (the default)
    now = next_footstep(steps[0], Command(0.0, 0.2, 0.5), CFG)
    assert now.lateral == 0.2 and now.turn == 0.5
    with pytest.raises(ValueError, match="max_lateral_change"):
        GaitConfig(max_lateral_change=-0.1)


def test_horizon_keeps_the_swings_it_would_rebuild_the_same():
    """Rolling the horizon reuses the swings of the footsteps it regenerates unchanged (the
    same objects) and gives the plan of rebuilding every swing, bit for bit."""
    cmd = Command(vx=0.25, vy=0.02, yaw_rate=0.1)
    kept = planner(cmd)
    rebuilt = planner(cmd)
    rebuilt._same_swing = lambda j, before: None  # every swing built anew
    reused = 0
    for t in np.arange(0.0, 6.0, 0.01):
        swings = list(kept._swings)
        if kept.update(t):  # the footsteps after the current one were regenerated
            ahead = kept._swings[kept._current_step(t) + 1 :]
            reused += sum(any(s is o for o in swings) for s in ahead)
        rebuilt.update(t)
        a, b = kept.reference(t), rebuilt.reference(t)
        for name in ("com_pos", "com_vel", "zmp", "feet", "feet_rate", "next_footsteps"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert reused > 0


class _EagerPlanner(GaitPlanner):
    """A planner that builds every swing an edit marks at once (after each edit)."""

    def shift_footstep(self, index, dx, dy, t):
        super().shift_footstep(index, dx, dy, t)
        self._settle()

    def _delay(self, first, shift, land_only=False):
        super()._delay(first, shift, land_only)
        self._settle()


def test_footstep_edits_build_each_marked_swing_once_with_the_eager_result():
    """Edits mark the swings they change and the replan builds each once: the plan of building
    them after every edit, bit for bit, and no marker reaches the plan."""
    cmd = Command(vx=0.25, vy=0.02, yaw_rate=0.1)
    lazy, eager = planner(cmd), GaitPlanner.__new__(_EagerPlanner)
    eager.__dict__.update(planner(cmd).__dict__)
    edits = 0
    for t in np.arange(0.0, 6.0, 0.01):
        for gp in (lazy, eager):
            gp.update(t)
        plan = lazy.plan
        k = lazy._current_step(t)
        if k >= 2 and round(t * 100) % 37 == 0 and k + 2 < len(plan.placements) - 1:
            for gp in (lazy, eager):
                if t < gp.plan.t_lift[k + 1]:
                    gp.set_single_support(k + 1, 0.35, t)
                if gp.plan.t_lift[k] <= t < gp.plan.t_land[k]:
                    gp.shift_footstep(k, 0.01, -0.005, t)
                gp.shift_footstep(k + 1, -0.02, 0.01, t)
                gp.shift_footstep(k + 2, 0.015, 0.0, t)
                gp.replan(t)
            edits += 1
        assert all(isinstance(s, SwingTrajectory | None) for s in lazy.plan.swings)
        a, b = lazy.reference(t), eager.reference(t)
        for name in ("com_pos", "com_vel", "zmp", "feet", "feet_rate", "next_footsteps"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert edits >= 5


def test_quintic_of_vectors_is_the_array_formula_bit_for_bit():
    """The per-component fast path of quintic_coeffs gives the array formula's bits."""
    from lipgym.gait.swing import quintic_coeffs

    rng = np.random.default_rng(5)
    for _ in range(200):
        p0, v0, a0, p1, v1 = (rng.standard_normal(3) for _ in range(5))
        T = float(rng.uniform(0.05, 1.0))
        for end in (None, v1):
            fast = quintic_coeffs(p0, v0, a0, p1, T, v1=end)
            arrays = quintic_coeffs(p0[None], v0[None], a0[None], p1[None], T, v1=end)
            assert fast.shape == (6, 3)
            np.testing.assert_array_equal(fast, arrays[:, 0])


def test_swing_position_is_the_state_position():
    sw = SwingTrajectory.between([0.0, 0.1, 0.0], [0.3, 0.12, 0.2], 1.0, 1.4, 0.08, 0.01)
    sw = sw.through(1.1, [0.15, 0.2, 0.1], 1.25, [0.5, 0.0, 0.3], [0.3, 0.12, 0.2])
    for t in np.linspace(1.1, 1.4, 31):
        np.testing.assert_array_equal(sw.position(t), sw.state(t)[0])
    np.testing.assert_allclose(sw.target, [0.3, 0.12, 0.2], atol=1e-12)


def test_swing_queries_are_the_array_horner_bit_for_bit():
    """Position, state and target evaluate the quintic per component in plain floats: the bits
    of Horner's rule on the (6, 3) coefficient array, which the plans depend on."""

    def horner(c, tau):
        p, v, a = c[5], 5 * c[5], 20 * c[5]
        for k in (4, 3, 2, 1, 0):
            p = p * tau + c[k]
        for k in (4, 3, 2, 1):
            v = v * tau + k * c[k]
        for k in (4, 3, 2):
            a = a * tau + k * (k - 1) * c[k]
        return p, v, a

    rng = np.random.default_rng(7)
    for _ in range(50):
        start, target = rng.uniform(-1, 1, 3), rng.uniform(-1, 1, 3)
        t_lift = float(rng.uniform(0, 5))
        t_land = t_lift + float(rng.uniform(0.2, 0.6))
        sw = SwingTrajectory.between(start, target, t_lift, t_land, 0.08, 0.01)
        t_via = t_lift + 0.5 * (t_land - t_lift)
        via = sw.through(t_lift + 0.01, rng.uniform(-1, 1, 3), t_via, rng.uniform(-1, 1, 3), target)
        for s in (sw, via):
            for t in np.linspace(s.t_lift, s.t_land, 9)[:-1]:
                c, t0 = (s.via_xy_yaw, s.t_via) if t >= s.t_via else (s.xy_yaw, s.t_lift)
                want = horner(c, t - t0)
                got = s.state(t)
                for w, g in zip(want, got, strict=True):
                    assert w.tobytes() == g.tobytes()
                assert s.position(t).tobytes() == want[0].tobytes()
            c, t0 = (s.via_xy_yaw, s.t_via) if s.via_xy_yaw is not None else (s.xy_yaw, s.t_lift)
            assert s.target.tobytes() == horner(c, s.t_land - t0)[0].tobytes()
