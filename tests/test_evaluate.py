"""evaluate.py's library end to end: a checkpoint against plan-only, the interface and the
controller it acts through, worker determinism, bad checkpoints and bad options.

The training run is shared (``trained_run`` in conftest.py); evaluations use short
episodes (``--max-episode-steps``: 40–150 env steps = 0.8–3 s) to stay fast.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import zipfile

import numpy as np
import pytest
from runtools import copy_run, untrained_run

from agents.evaluation import (
    EVAL_ENV,
    METRICS,
    Scenario,
    impulse_at_50,
    impulse_at_50_bounds,
    make_env,
    runner,
)
from agents.evaluation import cli as evaluate_cli
from lipgym.control import DEFAULT_PRESET, controller_preset
from lipgym.errors import CheckpointError

pytestmark = pytest.mark.slow  # a training run and many short evaluations


def test_train_then_evaluate_flat(trained_run, tmp_path):
    for name in ("checkpoints/step_2048", "final_model"):
        assert (trained_run / f"{name}.zip").is_file()
        assert (trained_run / f"{name}_vecnormalize.pkl").is_file()
    cfg = json.loads((trained_run / "config.json").read_text())
    assert cfg["num_timesteps"] == 2048
    assert cfg["status"] == "finished" and cfg["controller_preset"] == DEFAULT_PRESET
    out = tmp_path / "eval.json"
    evaluate_cli.main(
        [str(trained_run), "--suite", "flat", "--episodes", "2", "--max-episode-steps", "50",
         "--json", str(out), "--csv", str(tmp_path / "eval.csv"), "--quiet"]
    )  # fmt: skip
    report = json.loads(out.read_text())
    agents = [r["agent"] for r in report["results"]]
    assert agents == ["plan-only", "run"]
    for r in report["results"]:
        assert r["scenario"] == "flat" and r["episodes"] == 2
        assert set(METRICS) <= set(r)
        assert r["push_impulse_50_Ns"] is None  # not a push scenario
        for k in set(METRICS) - {"push_impulse_50_Ns"}:
            assert isinstance(r[k], float | int) and math.isfinite(r[k]), k
        assert r["survival_rate"] == 1.0 and r["distance_m"] > 0.02
    assert report["results"][0]["mean_abs_residual"] == 0.0
    assert report["results"][1]["mean_abs_residual"] > 0.0
    # trained on the evaluation's config; the episode-length cap is not a mismatch
    assert report["config_mismatches"] == {"run": []}
    assert report["suite"] == "flat" and report["seed"] == 0 and "versions" in report
    assert len((tmp_path / "eval.csv").read_text().splitlines()) == 3


def test_checkpoint_acts_through_its_training_interface(trained_run, tmp_path):
    run = copy_run(trained_run, tmp_path / "scratch")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["prior"] = "none"  # as if trained from scratch
    cfg_path.write_text(json.dumps(cfg))
    report = runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=60)
    assert report["agents"][0]["interface"] == {}
    assert report["agents"][1]["interface"]["prior"] == "none"
    assert report["config_mismatches"] == {"scratch": []}
    plan, scratch = report["results"]
    assert plan["distance_m"] > 0.05  # walks (the start transfer is 0.6 s of the 1.2 s)
    assert abs(scratch["distance_m"]) < 0.5 * plan["distance_m"]  # nominal pose: stands


def test_checkpoint_on_the_step_adjustment_gets_its_controller_and_baseline(trained_run, tmp_path):
    """Trained on top of the step adjustment: it acts with it, and plan-only on its preset runs."""
    run = copy_run(trained_run, tmp_path / "sa")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["controller"] = dataclasses.asdict(controller_preset("step-adjust"))
    cfg_path.write_text(json.dumps(cfg))
    report = runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=60)
    names = [a["name"] for a in report["agents"]]
    assert names == ["plan-only", "plan-only(step-adjust)", "sa"]
    presets = [DEFAULT_PRESET, "step-adjust", "step-adjust"]
    assert [a["preset"] for a in report["agents"]] == presets
    assert report["agents"][0]["interface"] == {}
    assert report["agents"][1]["interface"] == {"controller": "step-adjust"}
    assert report["agents"][2]["interface"]["controller"] == "step-adjust"
    assert report["config_mismatches"] == {"sa": []}
    assert [r["agent"] for r in report["results"]] == names
    # the episodes are built with the agent's controller
    sc = runner._STATE["scenarios"][0]
    for agent, on in zip(runner._STATE["agents"], (False, True, True), strict=True):
        env = make_env(EVAL_ENV, runner.episode_overrides(sc, None, 0, agent))
        assert env.unwrapped.config.controller.step_adjust.enabled is on
        env.close()
    # --env-kwargs set that controller for every agent: no second baseline
    report = runner.evaluate(
        [run], suite="flat", episodes=1, max_episode_steps=20,
        env_kwargs={"controller": "step-adjust"},
    )  # fmt: skip
    assert [a["name"] for a in report["agents"]] == ["plan-only", "sa"]
    assert report["agents"][0]["interface"] == {}


def test_checkpoint_on_the_step_timing_gets_it_and_its_baseline(trained_run, tmp_path):
    """Every step-adjust setting a checkpoint trained with is part of its prior, and of the
    baseline beside it; settings at their defaults are not carried."""
    run = copy_run(trained_run, tmp_path / "st")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["controller"] = dataclasses.asdict(controller_preset("classic"))
    sa = cfg["env_config"]["controller"]["step_adjust"]
    sa.update(enabled=True, step_timing=True, timing_lateral=False)
    cfg_path.write_text(json.dumps(cfg))
    report = runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=20)
    names = [a["name"] for a in report["agents"]]
    base = "plan-only(step-timing)"  # the preset's name
    assert names == ["plan-only", base, "st"]
    assert report["agents"][1]["interface"] == {"controller": "step-timing"}
    assert report["agents"][2]["interface"]["controller"] == "step-timing"
    assert report["config_mismatches"] == {"st": []}
    sc = runner._STATE["scenarios"][0]
    for agent, on in zip(runner._STATE["agents"], (False, True, True), strict=True):
        env = make_env(EVAL_ENV, runner.episode_overrides(sc, None, 0, agent))
        sa_cfg = env.unwrapped.config.controller.step_adjust
        assert (sa_cfg.enabled, sa_cfg.step_timing, sa_cfg.timing_lateral) == (on, on, not on)
        env.close()


def test_checkpoint_on_other_controller_settings_gets_them_and_its_baseline(trained_run, tmp_path):
    """Any controller option a checkpoint trained with (here a stabilizer gain) is part of its
    prior: it acts with it, and so does the plan-only baseline beside it."""
    run = copy_run(trained_run, tmp_path / "gain")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["controller"] = dataclasses.asdict(controller_preset("classic"))
    cfg["env_config"]["controller"]["stabilizer"]["dcm_gain"] = 3.5
    cfg_path.write_text(json.dumps(cfg))
    report = runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=20)
    names = [a["name"] for a in report["agents"]]
    assert names == ["plan-only", "plan-only(stabilizer.dcm_gain=3.5)", "gain"]
    want = {"controller": "classic", "controller.stabilizer.dcm_gain": 3.5}
    assert report["agents"][1]["interface"] == want
    assert report["config_mismatches"] == {"gain": []}
    sc = runner._STATE["scenarios"][0]
    for agent, gain in zip(runner._STATE["agents"], (4.0, 3.5, 3.5), strict=True):
        env = make_env(EVAL_ENV, runner.episode_overrides(sc, None, 0, agent))
        assert env.unwrapped.config.controller.stabilizer.dcm_gain == gain
        env.close()


def test_baseline_names_are_the_controller_presets():
    """A baseline is named by its controller's preset; by its options where it matches none;
    what --env-kwargs set for every agent is no one's own controller."""
    from agents.evaluation import STEP_ADJUST, baseline_agents

    classic = {"controller": "classic"}  # a checkpoint's interface names its base controller
    timing = {"controller.step_adjust.step_timing": True}
    lateral = {"controller.step_adjust.timing_lateral": False}
    gain = {"controller.stabilizer.dcm_gain": 4.0}
    dcm4 = {**classic, STEP_ADJUST: True, **timing, **lateral, **gain}
    agents = baseline_agents([dcm4, {}, {"controller": DEFAULT_PRESET}])
    assert [a.name for a in agents] == ["plan-only", "plan-only(step-timing-dcm4)"]
    assert [a.preset for a in agents] == [DEFAULT_PRESET, "step-timing-dcm4"]
    (_, custom) = baseline_agents([{**classic, STEP_ADJUST: True, **timing}])  # no preset
    assert custom.name == "plan-only(step_adjust.enabled=True,step_adjust.step_timing=True)"
    assert custom.preset is None
    (_, old) = baseline_agents([classic])  # the controller registered before quick-recovery
    assert old.name == "plan-only(classic)" and old.preset == "classic"
    shared = {STEP_ADJUST: True, **gain}
    names = [a.name for a in baseline_agents([{**classic, **shared, **timing, **lateral}], shared)]
    assert names == ["plan-only", "plan-only(step-timing-dcm4)"]  # the controller it runs
    assert [a.name for a in baseline_agents([shared], shared)] == ["plan-only"]
    assert [a.name for a in baseline_agents([dcm4], own_controller=False)] == ["plan-only"]


def test_a_checkpoint_interface_names_its_controller_preset():
    """A training config's controller becomes its preset's name (a stored config lacking a
    newer field reads it as the classic default), or classic and the options away from it."""
    from agents.evaluation import interface_of

    stored = dataclasses.asdict(controller_preset("classic"))
    del stored["recovery"]  # written before the controller had recovery stepping
    assert interface_of({"controller": stored, "action": "joint"}) == {
        "action": "joint",
        "controller": "classic",
    }
    stored["stabilizer"]["dcm_gain"] = 3.5
    assert interface_of({"controller": stored}) == {
        "controller": "classic",
        "controller.stabilizer.dcm_gain": 3.5,
    }
    quick = dataclasses.asdict(controller_preset("quick-recovery"))
    assert interface_of({"controller": quick}) == {"controller": "quick-recovery"}


def test_a_preset_given_for_every_agent_replaces_their_own_controller():
    """--env-kwargs controller=<preset> sets every agent's whole controller: a checkpoint's own
    controller options do not apply on top of it, and no second baseline runs."""
    from agents.evaluation import STEP_ADJUST, baseline_agents
    from agents.evaluation.priors import with_shared

    own = {STEP_ADJUST: True, "controller.stabilizer.dcm_gain": 4.0, "action": "plan"}
    merged = with_shared(own, {"controller": "step-adjust"})
    assert merged == {"action": "plan", "controller": "step-adjust"}
    assert [a.name for a in baseline_agents([merged], {"controller": "step-adjust"})] == [
        "plan-only"
    ]
    assert with_shared(own, {"controller.stabilizer.dcm_gain": 5.0}) == {
        **own,
        "controller.stabilizer.dcm_gain": 5.0,
    }


def test_workers_and_batches_give_identical_results(trained_run):
    """Forked workers, and episodes run at once as the robots of a vector env, give the
    results of one env per episode in this process."""
    kw = dict(suite="flat", episodes=3, seed=7, max_episode_steps=40)
    one = runner.evaluate([trained_run], workers=1, batch=1, **kw)
    two = runner.evaluate([trained_run], workers=2, batch=2, **kw)
    assert one["results"] == two["results"]
    assert [r["agent"] for r in one["results"]] == ["plan-only", "run"]
    assert two["executor"] == {"kind": "pool", "workers": 2, "batch": 2}


def test_run_episodes_gives_the_records_of_run_episode(robot):
    """Episodes with their own push draws and lengths, run at once: each record is that of the
    episode run alone (plan-only; a push delivered in each)."""
    from agents.evaluation.episode import run_episode, run_episodes
    from agents.evaluation.specs import PLAN_ONLY

    draws = [(0.2, 0.0, 40), (0.3, 1.5, 30), (0.25, -2.5, 45)]
    overrides = [
        {
            "push": True,
            "push_interval_range": (t, t),
            "push_angle_range": (a, a),
            "push_impulse_range": (20.0, 20.0),
            "max_episode_steps": m,
        }
        for t, a, m in draws
    ]
    seeds = [3, 9, 4]
    env_id = "lipgym/G1Walk-v0"
    together = run_episodes(PLAN_ONLY, env_id, overrides, seeds, robot=robot)
    alone = [
        run_episode(PLAN_ONLY, env_id, o, s, robot=robot)
        for o, s in zip(overrides, seeds, strict=True)
    ]
    assert together == alone
    assert all(r["push_delivered_Ns"] > 0 for r in alone)
    assert all(r["steps"] <= m for r, (*_, m) in zip(alone, draws, strict=True))
    with pytest.raises(ValueError, match="as long"):
        run_episodes(PLAN_ONLY, env_id, overrides, seeds[:2], robot=robot)


def _pickles_only(run):
    """The run without its safe files: evaluation reads its (trusted) pickles."""
    for stem in (run / "final_model", run / "best" / "best_model"):
        for suffix in (".safetensors", ".json"):
            stem.with_suffix(suffix).unlink(missing_ok=True)
    return run


def test_corrupt_checkpoint_names_the_file(trained_run, tmp_path):
    run = _pickles_only(copy_run(trained_run, tmp_path / "corrupt"))
    zpath = run / "final_model.zip"
    data = zpath.read_bytes()
    with zipfile.ZipFile(zpath) as zf:  # inside policy.pth: the end record left is that of
        cut = zf.getinfo("policy.pth").header_offset + 100  # pytorch_variables.pth (a zip too)
    for size in (len(data) // 2, cut):
        zpath.write_bytes(data[:size])
        with pytest.raises(CheckpointError, match=re.escape(f"{zpath}")):
            runner.evaluate([run], episodes=1, max_episode_steps=5)
    run2 = _pickles_only(copy_run(trained_run, tmp_path / "corrupt_norm"))
    npath = run2 / "final_model_vecnormalize.pkl"
    npath.write_bytes(npath.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=re.escape(f"{npath}")):
        runner.evaluate([run2], episodes=1, max_episode_steps=5)


def test_action_size_mismatch_and_config_diff(tmp_path):
    run = untrained_run(
        tmp_path / "plan", {"action": "plan", "plan_zmp_scale": 0.03, "obs_noise": 0.5}
    )
    # forcing another action than the training's: the spaces do not fit
    with pytest.raises(CheckpointError, match=r"final_model.zip.*action_space \(4,\).*\(12,\)"):
        runner.evaluate([run], episodes=1, max_episode_steps=5, env_kwargs={"action": "joint"})
    # by default it acts through its training interface (action, scales); what still differs is
    # reported field by field, and what the push scenarios set themselves (push, impulses,
    # ranges, length) is not
    report = runner.evaluate([run], suite="push-fixed-phase", episodes=1, max_episode_steps=3)
    assert report["agents"][1]["interface"]["plan_zmp_scale"] == 0.03
    (diff,) = report["config_mismatches"]["plan"]
    assert diff["field"] == "obs_noise"
    assert (diff["trained"], diff["evaluated"]) == (0.5, 0.0)
    assert diff["scenarios"] == ["push-sagittal", "push-lateral"]
    assert len(report["results"]) == 4


def test_untrained_policy_walks_like_plan_only(tmp_path):
    run = untrained_run(tmp_path / "fresh", {})
    report = runner.evaluate([run], suite="flat", episodes=3, max_episode_steps=150)
    base, fresh = report["results"]
    assert fresh["mean_abs_residual"] < 0.05
    assert fresh["survival_rate"] == base["survival_rate"] == 1.0
    assert abs(fresh["distance_m"] - base["distance_m"]) <= 0.1 * base["distance_m"]


def test_unavailable_optional_scenario_is_skipped(monkeypatch):
    def suite(name, *args, **kwargs):
        return [Scenario("flat"), Scenario("rough", overrides={"terrain": "lava"}, optional=True)]

    monkeypatch.setattr(runner, "build_suite", suite)
    report = runner.evaluate([], suite="all", episodes=1, max_episode_steps=5)
    assert [r["scenario"] for r in report["results"]] == ["flat"]
    (skip,) = report["skipped"]
    assert skip["scenario"] == "rough" and "ConfigError" in skip["reason"]


def test_impulse_at_50_interpolates():
    curve = [{"impulse_Ns": j, "survival": s} for j, s in ((2, 1.0), (4, 0.75), (6, 0.25))]
    assert impulse_at_50(curve) == pytest.approx(5.0)
    assert impulse_at_50(curve[:2]) is None  # never below 50 %
    assert impulse_at_50([{"impulse_Ns": 2, "survival": 0.0}]) is None  # below from the start
    # the bounds tell the two None apart
    assert impulse_at_50_bounds(curve) == (pytest.approx(5.0), pytest.approx(5.0))
    assert impulse_at_50_bounds(curve[:2]) == (4.0, None)
    assert impulse_at_50_bounds([{"impulse_Ns": 2, "survival": 0.0}]) == (0.0, 2.0)
    assert impulse_at_50_bounds([]) is None


def test_push_j50_by_direction():
    """Right survives up to 12 N·s, left only 2: pooled J50 12 (a 50 % plateau), by side 12 / 2."""
    from agents.evaluation import aggregate

    levels = (2.0, 6.0, 12.0, 15.0)
    sc = Scenario("push-lateral", levels=levels, directions=(("left", 1.6), ("right", -1.6)))
    zero = dict.fromkeys(
        ("distance_m", "vel_sq", "n_vel", "com_sq", "n_com", "zmp_sq", "n_zmp", "energy_J",
         "abs_action", "n_action", "mass_g_N"), 0.0,
    )  # fmt: skip
    eps = [
        {**zero, "time_s": 1.0, "steps": 10, "termination": None, "push_delivered_Ns": j,
         "level": li, "index": i, "survived": (j <= 2.0) if i % 2 == 0 else (j <= 12.0)}
        for li, j in enumerate(levels)
        for i in range(4)
    ]  # fmt: skip
    out = aggregate(eps, sc)
    assert out["push_impulse_50_Ns"] == pytest.approx(12.0)
    by_dir = out["push_impulse_50_by_direction_Ns"]
    assert by_dir["right"] == pytest.approx(12.0 + 0.5 / 1.0 * 3.0)  # 1.0 at 12, 0.0 at 15
    assert by_dir["left"] == pytest.approx(2.0 + 0.5 / 1.0 * 4.0)


def test_the_push_benchmark_pairs_its_draws_across_agents(trained_run):
    """Every agent and level runs episode i with the same env seed and push start (the draw),
    the sweep's outcome matrix covers every draw, and the report compares with plan-only."""
    report = runner.evaluate(
        [trained_run], suite="push", push_episodes=2, push_level_step=20.0, workers=1
    )
    (scenario,) = report["scenarios"]
    draws = scenario["draws"]
    assert len(draws) == 2 and [r["agent"] for r in report["results"]] == ["plan-only", "run"]
    for r in report["results"]:
        assert np.array(r["push_outcome"]).shape == (len(r["push_levels_Ns"]), 2)
        assert r["push_levels_Ns"][0] == 20.0 and r["survival_curve"][0]["episodes"] == 2
    for level, index in ((0, 1), (1, 0)):
        recs = [runner._run_job((a, 0, level, index)) for a in (0, 1)]
        assert recs[0]["seed"] == recs[1]["seed"]
        phase = draws[index][0]
        assert 0.0 <= phase < 1.0
        timing = runner._STATE["scenarios"][0].timing
        for rec in recs:  # the push started at the drawn phase (half a physics step early)
            t = timing.start(runner.agent_config(EVAL_ENV, None), phase)
            assert rec["push_start_s"] == pytest.approx(t, abs=0.002)
            assert rec["push_delivered_Ns"] == pytest.approx(20.0 * (level + 1), rel=1e-6)
    (row,) = report["push_vs_plan_only"]
    assert row["agent"] == "run" and row["baseline"] == "plan-only"
    assert row["verdict"] in ("better", "worse", "no measurable difference")


def test_a_push_sweep_goes_on_until_two_levels_without_a_survivor():
    from agents.evaluation.runner import _next_levels
    from agents.evaluation.scenarios import Scenario

    sc = Scenario("push", levels=(2.0, 4.0, 6.0, 8.0, 10.0, 12.0), draws=((3.5, 0.0, 330),) * 2)

    def recs(survival):
        return [
            {"agent": 0, "scenario": 0, "level": li, "survived": i < round(2 * s),
             "push_delivered_Ns": 1.0}
            for li, s in enumerate(survival)
            for i in range(2)
        ]  # fmt: skip

    assert _next_levels(recs([1.0, 1.0]), 0, 0, sc, 2) == [2, 3]  # far from 0: two more
    assert _next_levels(recs([1.0, 0.5]), 0, 0, sc, 2) == [2]
    assert _next_levels(recs([1.0, 0.0, 0.5, 0.0]), 0, 0, sc, 2) == [4]  # not twice running
    assert _next_levels(recs([1.0, 0.5, 0.0, 0.0]), 0, 0, sc, 2) == []
    assert _next_levels(recs([1.0] * 6), 0, 0, sc, 2) == []  # the last level
    unpushed = [{**r, "push_delivered_Ns": 0.0} for r in recs([1.0, 1.0])]
    assert _next_levels(unpushed, 0, 0, sc, 2) == []  # capped before the push: no sweep
