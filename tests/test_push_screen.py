"""The quick push screen (agents.tools.push_screen) and the pushed step of the push suite."""

from __future__ import annotations

import math

import gymnasium as gym
import pytest

from agents.evaluation.scenarios import PUSH_STEP, build_suite, default_push_step, push_time
from agents.tools.push_screen import format_screen, screen
from lipgym.envs import make_config

EVAL_ENV = "lipgym/G1Walk-v0"


def _base(**kwargs):
    return make_config(None, **{**(gym.spec(EVAL_ENV).kwargs or {}), **kwargs})


def test_push_step_moves_the_push_by_whole_steps():
    cfg = _base(controller="classic")
    gait = cfg.controller.gait
    dt = 0.002
    later = push_time(cfg, dt, PUSH_STEP + 1) - push_time(cfg, dt, PUSH_STEP)
    assert later == pytest.approx(gait.single_support + gait.double_support, abs=1e-9)
    with pytest.raises(ValueError, match="push_step"):
        push_time(cfg, dt, 0)


def test_a_gait_with_shorter_steps_pushes_a_later_step():
    # a gait of 0.4 s single support pushes step 4 at 2.72 s: the env would push again at 5.5 s
    base = _base(controller="classic", **{"controller.gait.single_support": 0.4})
    with pytest.raises(ValueError, match=r"push_step 4 .*push a later step"):
        build_suite("push-fixed-phase", base, 10.0, 1.0, 0.002, push_step=4)
    with pytest.raises(ValueError, match=r"push_step 4 lifts off at 2.60 s.*push a later step"):
        build_suite("push", base, 10.0, 1.0, 0.002, push_step=4)
    # by default both suites push the first step that leaves the second push outside
    assert default_push_step(base) == PUSH_STEP + 1
    assert default_push_step(_base(controller="classic")) == PUSH_STEP  # the 0.8 s steps'
    (sagittal, _) = build_suite("push-fixed-phase", base, 10.0, 1.0, 0.002)
    t = sagittal.episode_overrides(None, 0, base)["push_interval_range"][0]
    assert t == pytest.approx(push_time(base, 0.002, 5))
    # the push benchmark's stride starts at the lift-off of that step: 3.2 s there
    (bench,) = build_suite("push", base, 10.0, 1.0, 0.002, push_episodes=3)
    starts = [bench.episode_overrides(0, i, base)["push_interval_range"][0] for i in range(3)]
    assert all(3.2 - 0.002 <= t < 3.2 + 1.2 for t in starts)
    explicit = build_suite("push", base, 10.0, 1.0, 0.002, push_step=5, push_episodes=3)
    assert [explicit[0].episode_overrides(0, i, base) for i in range(3)] == [
        bench.episode_overrides(0, i, base) for i in range(3)
    ]


def test_each_agent_is_pushed_at_the_drawn_phase_of_its_own_gait():
    quick = _base(controller="quick-recovery")
    slow = _base()
    (bench,) = build_suite("push", slow, 10.0, 1.0, 0.002, push_episodes=8)
    for cfg in (slow, quick):
        gait = cfg.controller.gait
        t0 = gait.lift_off(default_push_step(cfg))
        for i, (phase, _) in enumerate(bench.draws):
            ep = bench.episode_overrides(2, i, cfg)
            t = ep["push_interval_range"][0]
            assert t == pytest.approx(t0 + phase * 2 * gait.step_duration, abs=0.002)
            end = ep["max_episode_steps"] * cfg.control_dt  # the episode ends 3 s after it
            assert t + 3.0 - 1e-9 <= end < t + 3.0 + cfg.control_dt
    # the fixed-phase push: 30 % into the pushed single support of either gait
    (sagittal, _) = build_suite("push-fixed-phase", slow, 10.0, 1.0, 0.002)
    for cfg in (slow, quick):
        gait = cfg.controller.gait
        t = sagittal.episode_overrides(None, 0, cfg)["push_interval_range"][0]
        lift = gait.lift_off(default_push_step(cfg))
        assert (t - lift) / gait.single_support == pytest.approx(0.3, abs=0.01)
    with pytest.raises(ValueError, match="cfg"):
        bench.episode_overrides(0, 0)


def test_screen_counts_each_direction_of_the_suite_episodes():
    rows = screen(levels=(0.0, 30.0), episodes=2, workers=1)
    assert [r["impulse_Ns"] for r in rows] == [0.0, 30.0]
    assert all(r["agent"] == "plan-only" for r in rows)
    # no push: both episodes survive; 30 N·s (3.3 × plan-only's sagittal J50) falls both ways
    assert rows[0]["forward"] == [1, 1] and rows[0]["backward"] == [1, 1]
    assert rows[1]["forward"] == [0, 1] and rows[1]["backward"] == [0, 1]
    table = format_screen(rows).splitlines()
    assert table[0] == "| agent | impulse N·s | forward | backward |"
    assert table[-1] == "| plan-only | 30 | 0/1 | 0/1 |"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scenario": "push-up"}, "scenario"),
        ({"episodes": 0}, "episodes"),
        ({"levels": (math.nan,)}, "levels"),
        ({"levels": ()}, "levels"),
        ({"workers": 0}, "workers"),
        ({"plan_only": False}, "nothing to screen"),
    ],
)
def test_screen_rejects_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        screen(**kwargs)
