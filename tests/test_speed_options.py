"""Options for walking faster and following a joystick (lipgym.gait, lipgym.control.recovery,
lipgym.walk).

- ``correction_hold``: a replan's ZMP offset fades over the first transfer that starts at least
  that long after it (held on across a landing that comes sooner), and the recovery's model of
  it picks the same transfer.
- ``reach_margin``: the recovery's reach grows with the commanded step, and 0 keeps the fixed
  reach.
- ``joystick_commands``: the same seed gives the same schedule, within the ranges and holds;
  ``WalkScenario.commands`` is checked and followed.
"""

from __future__ import annotations

import bisect

import numpy as np
import pytest

from lipgym.control.recovery import _fade_landing
from lipgym.gait import Command, GaitConfig, GaitPlanner
from lipgym.walk import WalkScenario, joystick_commands, simulate_walk


def _planner(**kw) -> tuple[GaitConfig, GaitPlanner]:
    gait = GaitConfig(single_support=0.45, double_support=0.04, **kw)
    w = 0.5 * gait.step_width
    return gait, GaitPlanner(gait, [0.0, w, 0.0], [0.0, -w, 0.0], [0.0, 0.0], command=Command(0.3))


@pytest.mark.parametrize("hold", [0.0, 0.15, 0.3])
@pytest.mark.parametrize("into", [0.05, 0.3, 0.42, 0.46])
def test_the_correction_is_held_past_a_landing_that_comes_sooner_than_hold(hold, into):
    _, planner = _planner(correction_hold=hold)
    t = planner.plan.t_lift[5] + into
    planner.update(t)
    ref = planner.reference(t)
    plan = planner.replan(t, ref.com_pos, ref.com_vel + np.array([0.05, 0.0]))  # off the plan
    a, _ = plan.correction_fade
    if hold > 0.0:
        assert a - t >= hold - 1e-9 or a == plan.t_land[-1]  # no transfer starts sooner
    k = bisect.bisect_right(plan.t_lift, t) - 1
    j = _fade_landing(plan, t, k, hold)  # the recovery's model of the same rule
    assert plan.t_land[j] == pytest.approx(a)


def test_reach_margin_lets_a_fast_walk_step_further():
    from lipgym.control import RecoveryConfig, RecoveryStepper

    reached = {}
    for margin, most in ((0.0, 0.25), (0.15, 0.3 * 0.49 + 0.15)):
        gait, planner = _planner()
        rec = RecoveryStepper(RecoveryConfig(enabled=True, reach_margin=margin), gait)
        t = planner.plan.t_lift[5] + 0.1
        planner.update(t)
        k = bisect.bisect_right(planner.plan.t_lift, t) - 1
        ref = planner.reference(t)
        assert rec.update(planner, t, ref.com_pos, ref.com_vel + gait.omega * np.array([0.3, 0]))
        stance, landing = planner.plan.placements[k - 1], planner.plan.placements[k]
        reached[margin] = landing.x - stance.x
        assert reached[margin] <= max(0.25, most) + 1e-9
    assert reached[0.0] <= 0.25 + 1e-9 < reached[0.15] - 0.01  # the fixed reach held it back


def test_joystick_commands_are_seeded_and_within_their_ranges():
    a = joystick_commands(60.0, 3, vx=(0.0, 0.5), vy=(-0.2, 0.2), yaw_rate=(-0.5, 0.5))
    assert a == joystick_commands(60.0, 3, vx=(0.0, 0.5), vy=(-0.2, 0.2), yaw_rate=(-0.5, 0.5))
    assert a != joystick_commands(60.0, 4, vx=(0.0, 0.5), vy=(-0.2, 0.2), yaw_rate=(-0.5, 0.5))
    t = np.array([c[0] for c in a])
    assert t[0] == 0.0 and t[-1] < 60.0
    assert np.all((np.diff(t) >= 3.0) & (np.diff(t) <= 5.0))
    c = np.array([x[1:] for x in a])
    assert np.all((c[:, 0] >= 0.0) & (c[:, 0] <= 0.5) & (np.abs(c[:, 1]) <= 0.2))
    assert np.all(np.abs(c[:, 2]) <= 0.5)


def test_a_walk_follows_its_command_schedule():
    with pytest.raises(ValueError, match="increasing"):
        WalkScenario(commands=((2.0, 0.1, 0.0, 0.0), (1.0, 0.2, 0.0, 0.0)))
    with pytest.raises(ValueError, match="finite"):
        WalkScenario(commands=((0.0, float("nan"), 0.0, 0.0),))
    # stand still, then walk forward from 1.5 s on: the CoM stays put, then moves ahead
    scenario = WalkScenario(
        speed=0.0, duration=4.0, stand=0.5, commands=((1.5, 0.25, 0.0, 0.0),), record=True
    )
    res = simulate_walk(scenario)
    assert not res.fell
    t, com = np.asarray(res.series["t"]), np.asarray(res.series["com"])
    assert np.ptp(com[t < 1.5, 0]) < 0.05
    assert com[-1, 0] - com[t < 1.5, 0][-1] > 0.3


def test_stride_velocity_follows_a_turning_walk_and_the_cli_plots_it(tmp_path):
    from lipgym.walk import main
    from lipgym.walk_plot import stride_velocity

    # 0.2 m/s while turning at 0.3 rad/s: in the heading frame the speed is forward
    res = simulate_walk(WalkScenario(speed=0.2, yaw_rate=0.3, duration=8.0, record=True))
    v = stride_velocity(res, 0.98)
    steady = (v["t"] > 3.0) & (v["t"] < 7.5)
    assert np.mean(v["vx"][steady]) == pytest.approx(0.2, abs=0.03)
    assert abs(np.mean(v["vy"][steady])) < 0.03
    assert np.mean(v["yaw_rate"][steady]) == pytest.approx(0.3, abs=0.05)
    np.testing.assert_allclose(v["cmd"][steady], [[0.2, 0.0, 0.3]] * int(steady.sum()))
    png = tmp_path / "v.png"
    main(["--joystick", "1", "--duration", "3", "--stand", "0.5", "--plot-velocity", str(png)])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
