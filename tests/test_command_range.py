"""The command range: the registered gait plans every command the env accepts, its footsteps'
mean velocity the command; an unplannable command is refused naming the limit, never clipped."""

from __future__ import annotations

import dataclasses
import itertools
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import lipgym  # noqa: F401  (registers the ids)
from lipgym.control import DEFAULT_PRESET, controller_preset
from lipgym.envs import WalkEnvConfig
from lipgym.envs.command import COMMAND_LIMITS, PRIOR_ENVELOPE
from lipgym.gait import Command, GaitConfig, GaitPlanner, UnplannableCommand, check_plannable
from lipgym.gait.cadence import range_corners, step_timing
from lipgym.gait.footsteps import RIGHT, Footstep, PathPose, next_footstep
from lipgym.walk import main as walk_main

GAIT = controller_preset(DEFAULT_PRESET).gait
SIDESTEP = controller_preset("sidestep").gait
RAMP, STEPS = 16, 40  # footsteps skipped (the start ramps up), footsteps measured (even)


def planned_velocity(command: Command, gait: GaitConfig) -> np.ndarray:
    """The mean velocity (vx, vy in the path's heading frame, m/s; yaw rate, rad/s) of the
    footsteps ``next_footstep`` plans for ``command`` from standing, past the start ramp."""
    steps = [Footstep(RIGHT, 0.0, -0.5 * gait.step_width, 0.0, PathPose(0.0, 0.0, 0.0))]
    for _ in range(RAMP + STEPS):
        steps.append(next_footstep(steps[-1], command, gait))
    T = step_timing(command, gait).duration
    local = np.zeros(2)
    turn = 0.0
    for a, b in itertools.pairwise(steps[RAMP:]):
        mid = a.path.heading + 0.5 * (b.path.heading - a.path.heading)
        c, s = math.cos(mid), math.sin(mid)
        dx, dy = b.path.x - a.path.x, b.path.y - a.path.y
        local += (c * dx + s * dy, -s * dx + c * dy)
        turn += b.path.heading - a.path.heading
    return np.array([*local, turn]) / (STEPS * T)


def assert_within_5_percent(command: Command, gait: GaitConfig) -> None:
    """The planar velocity within 5 % of the commanded speed, the yaw rate within 5 %."""
    want = np.array([command.vx, command.vy, command.yaw_rate])
    got = planned_velocity(command, gait)
    planar = np.hypot(*(got[:2] - want[:2])) <= 0.05 * np.hypot(*want[:2]) + 1e-9
    assert planar and abs(got[2] - want[2]) <= 0.05 * abs(want[2]) + 1e-9, (command, got)


GRID = list(
    itertools.product(
        (-0.3, -0.1, 0.0, 0.3, 0.6, 0.7, 0.8, 0.9, 1.0),
        (-0.3, -0.15, 0.0, 0.2, 0.3),
        (-1.0, -0.5, 0.0, 0.35, 1.0),
    )
)


def test_every_command_of_the_grid_is_planned_at_its_velocity():
    """Plan level, the registered gait: the footsteps' mean velocity within 5 % of every command
    of a grid over the env's whole range (COMMAND_LIMITS' corners included)."""
    assert (-0.3, 1.0) == COMMAND_LIMITS["vx"] and COMMAND_LIMITS["vy"] == (-0.3, 0.3)
    assert COMMAND_LIMITS["yaw_rate"] == (-1.0, 1.0)
    for vx, vy, w in GRID:
        command = Command(vx, vy, w)
        check_plannable(command, GAIT)
        assert_within_5_percent(command, GAIT)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(*COMMAND_LIMITS["vx"]),
    st.floats(*COMMAND_LIMITS["vy"]),
    st.floats(*COMMAND_LIMITS["yaw_rate"]),
)
def test_any_command_in_the_limits_is_planned_at_its_velocity(vx, vy, w):
    command = Command(vx, vy, w)
    check_plannable(command, GAIT)
    assert_within_5_percent(command, GAIT)


@settings(max_examples=200, deadline=None)
@given(
    st.floats(*PRIOR_ENVELOPE["vx"]),
    st.floats(*PRIOR_ENVELOPE["vy"]),
    st.floats(*PRIOR_ENVELOPE["yaw_rate"]),
)
def test_inside_the_prior_envelope_the_registered_timing_is_the_nominal_one(vx, vy, w):
    """The schedule changes nothing where the fixed-timing gait plans the command: the same
    timing and the same footsteps, bit for bit."""
    command = Command(vx, vy, w)
    timing = step_timing(command, GAIT)
    assert (timing.single_support, timing.double_support) == (
        GAIT.single_support,
        GAIT.double_support,
    )
    fixed = dataclasses.replace(GAIT, cadence_speed=0.0, max_step_forward=SIDESTEP.max_step_forward)
    prev = Footstep(RIGHT, 0.0, -0.1, 0.0, PathPose(0.0, 0.0, 0.0))
    a = b = prev
    for _ in range(8):
        a, b = next_footstep(a, command, GAIT), next_footstep(b, command, fixed)
        assert a == b


def test_cadence_rises_with_speed_within_the_step_limits():
    speeds = (0.5, GAIT.cadence_speed, 0.85, 0.9, 0.95, 1.0)
    durations = [step_timing(Command(v), GAIT).duration for v in speeds]
    assert durations[0] == durations[1] == GAIT.step_duration  # nominal up to cadence_speed
    assert np.all(np.diff(durations[1:]) < 0)  # shorter steps, faster
    lengths = [v * d for v, d in zip(speeds, durations, strict=True)]
    assert np.all(np.diff(lengths) > -1e-12)  # and longer ones, up to the longest step
    assert max(lengths) == pytest.approx(GAIT.max_step_forward)
    assert min(durations) >= GAIT.min_step_duration


def test_the_planner_times_its_steps_by_the_schedule():
    """GaitPlanner lands its steps one scheduled step duration apart."""
    for command in (Command(1.0), Command(0.0, 0.3), Command(0.3)):
        gp = GaitPlanner(
            GAIT,
            np.array([0.0, 0.1, 0.0]),
            np.array([0.0, -0.1, 0.0]),
            np.zeros(2),
            command=command,
        )
        t_land = np.asarray(gp.plan.t_land, dtype=float)
        steady = np.diff(t_land[3:-1])  # after the first swing, before the closing stop
        assert steady.size >= 2
        np.testing.assert_allclose(steady, step_timing(command, GAIT).duration, atol=1e-12)


@pytest.mark.parametrize(
    ("gait", "command", "limit"),
    [
        (SIDESTEP, Command(1.0), "max_step_forward 0.35 m at the fixed step duration 0.49 s"),
        (SIDESTEP, Command(0.0, 0.3), "max_step_lateral"),
        (SIDESTEP, Command(0.0, 0.0, 1.0), "max_step_yaw"),
        (SIDESTEP, Command(-0.5), "max_step_backward"),
        (dataclasses.replace(GAIT, min_step_duration=0.45), Command(1.0), "min_step_duration"),
        (dataclasses.replace(GAIT, max_swing_speed=1.5), Command(1.0), "max_swing_speed"),
    ],
)
def test_an_unplannable_command_names_its_limit(gait, command, limit):
    with pytest.raises(UnplannableCommand, match="cannot be planned") as err:
        check_plannable(command, gait)
    assert limit in str(err.value)
    with pytest.raises(UnplannableCommand, match=limit.split()[0]):  # the planner refuses it
        GaitPlanner(
            gait, np.array([0, 0.1, 0]), np.array([0, -0.1, 0]), np.zeros(2), command=command
        )


def test_corners_of_a_box():
    assert len(range_corners((0.1, 0.3), (-0.1, 0.1), (0.0, 0.0))) == 4
    assert Command(1.0, -0.3, 1.0) in range_corners((-0.3, 1.0), (-0.3, 0.3), (-1.0, 1.0))


def test_registered_sampling_ranges_lie_inside_the_prior_envelope():
    for env_id in ("lipgym/G1Walk-v0", "lipgym/G1WalkPush-v0"):
        kwargs = gym.spec(env_id).kwargs
        cfg = WalkEnvConfig(**kwargs)
        assert cfg.controller == controller_preset(DEFAULT_PRESET)
        for key, (lo, hi) in PRIOR_ENVELOPE.items():
            a, b = getattr(cfg, f"{key}_range")
            assert lo <= a <= b <= hi, (env_id, key)
            assert COMMAND_LIMITS[key][0] <= lo < hi <= COMMAND_LIMITS[key][1]


def test_env_walks_the_fastest_and_the_corner_command(robot):
    env = gym.make("lipgym/G1Walk-v0", robot=robot, vx_range=(1.0, 1.0))
    try:
        _, info = env.reset(seed=0)
        np.testing.assert_array_equal(info["command"][0], 1.0)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        for _ in range(5):
            _, _, terminated, _, info = env.step(zero)
            assert not terminated
        _, info = env.reset(seed=1, options={"command": (1.0, 0.3, 1.0)})
        np.testing.assert_array_equal(info["command"], (1.0, 0.3, 1.0))
        for _ in range(5):
            env.step(zero)
    finally:
        env.close()


def test_env_refuses_what_its_controller_cannot_plan(robot):
    with pytest.raises(UnplannableCommand, match=r"vx_range \(0.9, 0.9\).*max_step_forward"):
        gym.make("lipgym/G1WalkSidestep-v0", robot=robot, vx_range=(0.9, 0.9))
    env = gym.make("lipgym/G1WalkSidestep-v0", robot=robot)
    try:
        env.reset(seed=0)
        with pytest.raises(ValueError, match=r'options\["command"\].*max_step_lateral'):
            env.reset(seed=0, options={"command": (0.2, 0.3, 0.0)})
        _, info = env.reset(seed=0, options={"command": (0.2, 0.1, 0.0)})  # and resets after
        np.testing.assert_array_equal(info["command"], (0.2, 0.1, 0.0))
    finally:
        env.close()


def test_walk_cli_plans_1_m_s_and_refuses_what_the_preset_cannot(capsys):
    metrics = walk_main(["--speed", "1.0", "--duration", "1.5", "--stand", "0"])
    assert metrics["duration_s"] > 0
    proc = subprocess.run(
        [sys.executable, "-m", "lipgym.walk", "--preset", "sidestep", "--speed", "1.0"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 2
    assert "max_step_forward" in proc.stderr and "--speed" in proc.stderr


def test_fast_gait_above_its_speed_only():
    from lipgym.gait.cadence import is_fast, swing_height

    assert GAIT.fast_speed > 0.0
    slow, fast = Command(GAIT.fast_speed), Command(GAIT.fast_speed + 0.1)
    assert not is_fast(slow, GAIT) and is_fast(fast, GAIT) and is_fast(Command(-0.7), GAIT)
    assert not is_fast(None, GAIT)
    assert swing_height(slow, GAIT) == GAIT.swing_height == SIDESTEP.swing_height
    assert swing_height(fast, GAIT) == GAIT.fast_swing_height > GAIT.swing_height
    gp = GaitPlanner(GAIT, np.array([0, 0.1, 0]), np.array([0, -0.1, 0]), np.zeros(2), command=fast)
    assert gp.plan.swings[3].height == GAIT.fast_swing_height


@pytest.mark.parametrize("command", [(0.3, 0.05, 0.1), (0.6, 0.2, 0.5)])
def test_what_sidestep_plans_the_registered_preset_walks_as_it_bit_for_bit(robot, command):
    """Up to the fast gait's speed, a command the preset registered before it plans is walked
    the same, episode for episode: the schedule changes only what it could not plan."""
    obs = {}
    for preset in (DEFAULT_PRESET, "sidestep"):
        env = gym.make("lipgym/G1Walk-v0", robot=robot, controller=preset)
        try:
            env.reset(seed=3, options={"command": command})
            zero = np.zeros(env.action_space.shape, dtype=np.float32)
            obs[preset] = np.stack([env.step(zero)[0] for _ in range(60)])
        finally:
            env.close()
    np.testing.assert_array_equal(obs[DEFAULT_PRESET], obs["sidestep"])
