"""The envelope suite of evaluate.py: its scenarios, the push benchmark at 0.5 m/s beside the
standard one, its own pooled mismatch figure, and commands an agent cannot plan reported per
agent instead of stopping the run.

Evaluations are plan-only (and one untrained checkpoint) on 1 episode per scenario, 1 push draw
and levels 20 N·s apart, episodes capped at a few seconds.
"""

from __future__ import annotations

import io
import json

import gymnasium as gym
import numpy as np
import pytest
from runtools import untrained_run

from agents.evaluation import cli as evaluate_cli
from agents.evaluation import runner
from agents.evaluation.compare import paired_across, push_comparisons, vs_plan_only
from agents.evaluation.push_metrics import push_benchmark_metrics
from agents.evaluation.push_report import plot_push_benchmark
from agents.evaluation.report import main as report_main
from agents.evaluation.report import print_report
from agents.evaluation.scenarios import (
    ALL_SUITES,
    ENVELOPE_MISMATCH_POOL,
    ENVELOPE_SPEEDS,
    MISMATCH_POOL,
    SUITES,
    build_suite,
)
from lipgym.envs import make_config
from lipgym.gait.cadence import check_plannable
from lipgym.gait.config import Command

ENVELOPE = [
    "speed-0.7",
    "speed-0.8",
    "speed-0.9",
    "speed-1",
    "sideways-0.3",
    "turning-1",
    "rough-3cm-0.3",
    "rough-3cm-0.5",
    "push-0.5",
    "mismatch-kp-60%",
    "mismatch-friction-0.2",
    "mismatch-latency-2",
]


def _suite(name, **kw):
    return build_suite(name, make_config(None), 10.0, 1.0, 0.002, **kw)


def test_the_envelope_suite_has_its_scenarios_and_is_not_in_all():
    assert "envelope" in SUITES and "envelope" not in ALL_SUITES
    assert ENVELOPE_SPEEDS == (0.7, 0.8, 0.9, 1.0)
    env = {s.name: s for s in _suite("envelope", push_episodes=3, seed=5)}
    assert list(env) == ENVELOPE
    assert not set(ENVELOPE) & {s.name for s in _suite("all", push_episodes=3)}
    straight = {"vy_range": (0.0, 0.0), "yaw_rate_range": (0.0, 0.0)}
    for v in ENVELOPE_SPEEDS:
        sc = env[f"speed-{v:g}"]
        assert sc.overrides == {"vx_range": (v, v), **straight, "max_episode_steps": 1500}
    side, turn = env["sideways-0.3"].overrides, env["turning-1"].overrides
    assert (side["vx_range"], side["vy_range"], side["yaw_rate_range"]) == (
        (0, 0),
        (0.3, 0.3),
        (0, 0),
    )
    assert (turn["vx_range"], turn["vy_range"], turn["yaw_rate_range"]) == ((0, 0), (0, 0), (1, 1))
    for v in (0.3, 0.5):
        sc = env[f"rough-3cm-{v:g}"]
        assert sc.optional and sc.overrides["terrain"] == "rough"
        assert sc.overrides["rough_amplitude"] == 0.03 and sc.overrides["vx_range"] == (v, v)
    # the push benchmark at 0.5 m/s: the standard one's draws, levels and timing
    (push,) = _suite("push", push_episodes=3, seed=5)
    fast = env["push-0.5"]
    assert fast.swept and push.swept
    assert (fast.draws, fast.levels, fast.timing) == (push.draws, push.levels, push.timing)
    assert fast.overrides == {**push.overrides, "vx_range": (0.5, 0.5)}
    # the mismatch scenarios on the standard ones' nominal randomization, their own pool
    std = {s.name: s for s in _suite("mismatch")}
    nominal = std["mismatch-kp-20%"].overrides | {"kp_scale_range": (1.0, 1.0)}
    assert env["mismatch-kp-60%"].overrides == nominal | {"kp_scale_range": (0.4, 0.4)}
    assert env["mismatch-friction-0.2"].overrides == nominal | {"friction_range": (0.2, 0.2)}
    assert env["mismatch-latency-2"].overrides == nominal | {"latency": 2}
    assert {s.pool for s in std.values()} == {MISMATCH_POOL}
    pools = {env[n].pool for n in ENVELOPE if n.startswith("mismatch-")}
    assert pools == {ENVELOPE_MISMATCH_POOL} != {MISMATCH_POOL}


def test_the_cli_takes_the_envelope_suite():
    p = evaluate_cli.build_parser()
    assert p.parse_args(["--suite", "envelope"]).suite == "envelope"
    assert p.parse_args(["--suite", "all,envelope"]).suite == "all,envelope"
    assert "envelope" in p.format_help()
    with pytest.raises(SystemExit):
        p.parse_args(["--suite", "envelopes"])


def _only(names):
    """build_suite restricted to the scenarios ``names``."""

    def suite(name, *args, **kwargs):
        return [s for s in build_suite(name, *args, **kwargs) if s.name in names]

    return suite


@pytest.mark.slow  # episodes
def test_push_0_5_and_the_envelope_mismatch_pool_in_the_report(monkeypatch, tmp_path):
    """push-0.5 gets the push benchmark's J50 (with its CI keys) and figures; the envelope's
    mismatch scenarios pool into their own figure, and episodes run with 2 ticks of latency."""
    monkeypatch.setattr(runner, "build_suite", _only({"mismatch-latency-2", "push-0.5"}))
    report = runner.evaluate(
        [], suite="envelope", episodes=1, push_episodes=1, push_level_step=20.0,
        max_episode_steps=400,
    )  # fmt: skip
    report = json.loads(json.dumps(report))  # the JSON as written
    by = {r["scenario"]: r for r in report["results"]}
    assert list(by) == ["push-0.5", "mismatch-latency-2"]
    push = by["push-0.5"]
    assert push["push_levels_Ns"][0] == 20.0 and np.array(push["push_outcome"]).shape[1] == 1
    for key in ("push_impulse_50_Ns", "push_impulse_50_ci_Ns", "push_impulse_50_bounds_Ns"):
        assert key in push
    assert push["push_impulse_50_by_sector_Ns"]
    assert all(rec["push_delivered_Ns"] > 0 for rec in [runner._run_job((0, 0, 0, 0))])
    assert by["mismatch-latency-2"]["pool"] == ENVELOPE_MISMATCH_POOL
    (pooled,) = report["pooled"]
    assert pooled["scenario"] == ENVELOPE_MISMATCH_POOL and pooled["episodes"] == 1
    assert pooled["scenarios"] == ["mismatch-latency-2"] and len(pooled["survival_ci"]) == 2
    assert report["not_plannable"] == [] and report["skipped"] == []
    sc = runner._STATE["scenarios"][1]
    env = runner.make_env(sc.env_id, runner.episode_overrides(sc, None, 0))
    assert env.unwrapped.config.perturbation.latency == 2
    env.close()
    out = io.StringIO()
    from rich.console import Console

    print_report(report, Console(file=out, width=200))
    assert "plan-only push-0.5: J50" in out.getvalue()
    assert f"plan-only {ENVELOPE_MISMATCH_POOL}: survival" in out.getvalue()
    files = plot_push_benchmark(report, tmp_path, str)
    assert [f.name for f in files] == ["push-0.5_benchmark.png", "push-0.5_directions.png"]


def _env_checks_the_command(monkeypatch):
    """The env's plannability check at construction (lipgym.gait.cadence.check_plannable on
    the top of each command range), in front of the runner's episodes."""

    def check(env_id, overrides):
        ov = {k: v for k, v in overrides.items() if k != "max_episode_steps"}
        cfg = make_config(None, **{**gym.spec(env_id).kwargs, **ov})
        top = Command(cfg.vx_range[1], cfg.vy_range[1], cfg.yaw_rate_range[1])
        check_plannable(top, cfg.controller.gait)

    def one(spec, env_id, overrides, *args, **kwargs):
        check(env_id, overrides)
        return real_one(spec, env_id, overrides, *args, **kwargs)

    def many(spec, env_id, overrides, *args, **kwargs):
        for ov in overrides:
            check(env_id, ov)
        return real_many(spec, env_id, overrides, *args, **kwargs)

    real_one, real_many = runner.run_episode, runner.run_episodes
    monkeypatch.setattr(runner, "run_episode", one)
    monkeypatch.setattr(runner, "run_episodes", many)


@pytest.mark.slow  # episodes
def test_a_command_an_agent_cannot_plan_is_reported_for_that_agent(monkeypatch, tmp_path):
    """On the classic preset's fixed 0.8 s steps 0.5 m/s is not plannable: push-0.5 is reported
    as such for the checkpoint and its baseline (with the env's message), plan-only runs it,
    and every agent runs the scenario it can plan."""
    _env_checks_the_command(monkeypatch)
    monkeypatch.setattr(runner, "build_suite", _only({"mismatch-latency-2", "push-0.5"}))
    run = untrained_run(tmp_path / "old", {"controller": "classic"})
    report = runner.evaluate(
        [run], suite="envelope", episodes=1, push_episodes=1, push_level_step=20.0,
        max_episode_steps=300,
    )  # fmt: skip
    names = ["plan-only", "plan-only(classic)", "old"]
    assert [a["name"] for a in report["agents"]] == names
    got = [(r["agent"], r["scenario"]) for r in report["results"]]
    assert got == [("plan-only", "push-0.5"), *((n, "mismatch-latency-2") for n in names)]
    unplannable = report["not_plannable"]
    assert [(u["agent"], u["scenario"]) for u in unplannable] == [
        ("plan-only(classic)", "push-0.5"),
        ("old", "push-0.5"),
    ]
    for u in unplannable:
        assert "cannot be planned" in u["reason"] and "max_step_forward" in u["reason"]
    assert report["push_vs_plan_only"] == []  # nothing to pair with
    assert report["config_mismatches"] == {"old": []}
    out = io.StringIO()
    from rich.console import Console

    print_report(report, Console(file=out, width=300))
    lines = [ln for ln in out.getvalue().splitlines() if ln.startswith("not plannable")]
    assert lines == [
        f"not plannable push-0.5 for {n}: {u['reason']}"
        for n, u in zip(names[1:], unplannable, strict=True)
    ]


def _swept(agent, scenario, fall_at, draws):
    """A push benchmark result of ``agent``: episode ``i`` survives below ``fall_at[i]``."""
    levels = (4.0, 8.0, 12.0, 16.0, 20.0)

    class Sc:
        name = scenario

    Sc.levels, Sc.draws = levels, draws
    eps = [
        {"level": li, "index": i, "survived": j < fall_at[i], "mass_g_N": 350.0,
         "last_second_speed_mps": 0.3, "command_speed_mps": 0.3}
        for li, j in enumerate(levels)
        for i in range(len(draws))
    ]  # fmt: skip
    m = push_benchmark_metrics(eps, Sc)
    return {"agent": agent, "scenario": scenario, "episodes": len(eps), "survival_rate": 0.5, **m}


def test_two_push_benchmarks_compare_each_on_its_own(tmp_path, capsys):
    """push and push-0.5 in one report: each agent is paired with plan-only scenario by
    scenario, the two mismatch pools stay apart, and a scenario plan-only could not plan
    is said so."""
    draws = tuple((k / 8, (k % 4) * np.pi / 2 - 0.1) for k in range(8))
    plan_push = [10.0, 14.0, 10.0, 14.0, 10.0, 14.0, 10.0, 14.0]
    better = [f + 6.0 for f in plan_push]
    plan_fast = [6.0, 10.0] * 4
    worse = [3.0, 5.0] * 4
    mis = {"episodes": 10, "vel_rms_mps": 0.05, "push_impulse_50_Ns": None}
    report = {
        "results": [
            _swept("plan-only", "push", plan_push, draws),
            _swept("res", "push", better, draws),
            _swept("plan-only", "push-0.5", plan_fast, draws),
            _swept("res", "push-0.5", worse, draws),
            {"agent": "plan-only", "scenario": "mismatch-kp-20%", "survival_rate": 0.5, **mis},
            {"agent": "res", "scenario": "mismatch-kp-20%", "survival_rate": 0.9, **mis},
            {
                "agent": "plan-only",
                "scenario": "mismatch-kp-60%",
                "survival_rate": 0.1,
                "pool": ENVELOPE_MISMATCH_POOL,
                **mis,
            },
            {
                "agent": "res",
                "scenario": "mismatch-kp-60%",
                "survival_rate": 0.2,
                "pool": ENVELOPE_MISMATCH_POOL,
                **mis,
            },
            {"agent": "res", "scenario": "speed-0.9", "survival_rate": 1.0, **mis},
        ],
        "not_plannable": [{"agent": "plan-only", "scenario": "speed-0.9", "reason": "too fast"}],
        "seed": 0,
        "push_episodes": 8,
        "push_speed_mps": 0.25,
    }
    pairs = {(r["scenario"], r["baseline"]): r for r in push_comparisons(report)}
    assert set(pairs) == {("push", "plan-only"), ("push-0.5", "plan-only")}
    assert pairs["push", "plan-only"]["verdict"] == "better"
    assert pairs["push-0.5", "plan-only"]["verdict"] == "worse"
    assert (
        pairs["push", "plan-only"]["difference"] > 0 > pairs["push-0.5", "plan-only"]["difference"]
    )
    rows = {(r["scenario"], r["metric"]): r for r in vs_plan_only(report)}
    assert rows["push-0.5", "push_impulse_50_Ns"]["noise"] == "worse"
    std, env = rows[MISMATCH_POOL, "survival_rate"], rows[ENVELOPE_MISMATCH_POOL, "survival_rate"]
    assert (std["plan_only"], std["value"], std["met"]) == (0.5, 0.9, True)
    assert (env["plan_only"], env["value"], env["met"]) == (0.1, 0.2, False)
    fast = rows["speed-0.9", "survival_rate"]
    assert fast["plan_only_text"] == "not plannable" and fast["met"] is None
    # across reports: the scenario must be named where a report has two push benchmarks
    with pytest.raises(ValueError, match="name the scenario"):
        paired_across((report, "res"), (report, "plan-only"))
    row = paired_across((report, "res"), (report, "plan-only"), scenario="push-0.5")
    assert row["scenario"] == "push-0.5"
    assert row["difference"] == pairs["push-0.5", "plan-only"]["difference"]
    # push-0.5 walks at 0.5 m/s whatever --push-speed the reports ran push at
    speeds = {"push": 0.25, "push-0.5": 0.5}
    report["scenarios"] = [
        {"name": n, "overrides": {"vx_range": [v, v]}} for n, v in speeds.items()
    ]
    other = json.loads(json.dumps(report))
    other["push_speed_mps"], other["scenarios"][0]["overrides"]["vx_range"] = 0.3, [0.3, 0.3]
    row = paired_across((report, "res"), (other, "plan-only"), scenario="push-0.5")
    assert row["difference"] == pairs["push-0.5", "plan-only"]["difference"]
    with pytest.raises(ValueError, match=r"push speeds differ: 0\.25 vs 0\.3"):
        paired_across((report, "res"), (other, "plan-only"), scenario="push")
    # the report's command line: --pair-scenario names it
    (tmp_path / "a.json").write_text(json.dumps(report))
    (tmp_path / "b.json").write_text(json.dumps(other))
    a, b = str(tmp_path / "a.json"), str(tmp_path / "b.json")
    report_main([a, "--pair", "res", b, "plan-only", "--pair-scenario", "push-0.5"])
    assert "res vs plan-only (push-0.5): J50 difference -" in capsys.readouterr().out


def test_two_push_benchmarks_get_their_own_figures(tmp_path):
    draws = tuple((k / 4, (k % 4) * np.pi / 2) for k in range(4))
    report = {
        "results": [
            _swept(a, sc, [10.0, 14.0, 6.0, 18.0], draws)
            for sc in ("push", "push-0.5")
            for a in ("plan-only", "res")
        ]
    }
    files = [f.name for f in plot_push_benchmark(report, tmp_path, str)]
    assert files == [
        "push_benchmark.png",
        "push_directions.png",
        "push-0.5_benchmark.png",
        "push-0.5_directions.png",
    ]
    assert all((tmp_path / f).stat().st_size > 0 for f in files)


@pytest.mark.slow  # episodes
def test_evaluate_plan_only_on_the_envelope_suite(tmp_path):
    """``evaluate.py --plan-only --suite envelope`` end to end, a few steps each: every
    scenario ran, or was skipped (a command the env rejects) or not plannable, with a reason."""
    out = tmp_path / "envelope.json"
    evaluate_cli.main(
        ["--plan-only", "--suite", "envelope", "--episodes", "1", "--push-episodes", "1",
         "--quick", "--max-episode-steps", "20", "--workers", "1", "--json", str(out),
         "--quiet"]
    )  # fmt: skip
    report = json.loads(out.read_text())
    assert report["suite"] == "envelope"
    ran = [r["scenario"] for r in report["results"]]
    skipped = [s["scenario"] for s in report["skipped"]]
    unplannable = [u["scenario"] for u in report["not_plannable"]]
    assert sorted(ran + skipped + unplannable) == sorted(ENVELOPE)
    assert all(s["reason"] for s in [*report["skipped"], *report["not_plannable"]])
    assert {"push-0.5", "mismatch-latency-2"} <= set(ran)
    if "mismatch-kp-60%" in ran:
        assert [p["scenario"] for p in report["pooled"]] == [ENVELOPE_MISMATCH_POOL]
