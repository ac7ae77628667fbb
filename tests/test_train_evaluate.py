"""train.py + evaluate.py end to end: a tiny training run, evaluation against plan-only, worker
determinism, bad checkpoints, resume, and the residual start of an untrained PPO policy.

One 2048-step training run (2 envs, DummyVecEnv) is shared by the module; evaluations use short
episodes (``--max-episode-steps``: 40–150 env steps = 0.8–3 s) to stay fast.
"""

from __future__ import annotations

import itertools
import json
import math
import re
import shutil
import sys
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # train.py, evaluate.py and agents/ live at the top level

import evaluate  # noqa: E402
import train  # noqa: E402
from agents.checkpoints import ALGOS, CheckpointError, atomic_write_json, save_checkpoint  # noqa: E402
from agents.evaluation import (  # noqa: E402
    EVAL_ENV,
    METRICS,
    PLAN_ONLY,
    Scenario,
    config_as_json,
    impulse_at_50,
    impulse_at_50_bounds,
    make_env,
)
from agents.hyperparams import load_hyperparams  # noqa: E402
from lipgym.envs import make_config  # noqa: E402

TRAIN_ARGS = [
    "--env", EVAL_ENV, "--total-timesteps", "2048", "--n-envs", "2", "--checkpoint-freq", "2048",
    "--eval-freq", "100000", "--eval-episodes", "2", "--no-progress", "--no-subproc",
]  # fmt: skip


def _train_args(total: int) -> list[str]:
    """TRAIN_ARGS with another ``--total-timesteps``."""
    i = TRAIN_ARGS.index("--total-timesteps") + 1
    return [*TRAIN_ARGS[:i], str(total), *TRAIN_ARGS[i + 1 :]]


@pytest.fixture(scope="module")
def trained_run(tmp_path_factory) -> Path:
    run = tmp_path_factory.mktemp("train") / "run"
    train.main([*TRAIN_ARGS, "--run-dir", str(run)])
    return run


def _copy(run: Path, dst: Path) -> Path:
    shutil.copytree(run, dst)
    return dst


def _untrained_run(path: Path, env_kwargs: dict, seed: int = 0) -> Path:
    """A run directory holding an untrained PPO (agents/ppo.yml) for ``env_kwargs``: the
    layout train.py writes, without any training step."""
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    hp = load_hyperparams("ppo", EVAL_ENV)
    venv = DummyVecEnv([lambda: gym.make(EVAL_ENV, **env_kwargs)])
    venv = VecNormalize(venv, gamma=hp["algo_kwargs"]["gamma"], **hp["normalize"])
    model = ALGOS["ppo"](hp["policy"], venv, seed=seed, device="cpu", **hp["algo_kwargs"])
    save_checkpoint(model, path / "final_model.zip")
    cfg = {
        "env": EVAL_ENV,
        "algo": "ppo",
        "env_kwargs": env_kwargs,
        "env_config": config_as_json(make_config(None, **env_kwargs)),
        "hyperparams": hp,
    }
    atomic_write_json(path / "config.json", cfg)
    venv.close()
    return path


def test_train_then_evaluate_flat(trained_run, tmp_path):
    for name in ("checkpoints/step_2048", "final_model"):
        assert (trained_run / f"{name}.zip").is_file()
        assert (trained_run / f"{name}_vecnormalize.pkl").is_file()
    cfg = json.loads((trained_run / "config.json").read_text())
    assert cfg["num_timesteps"] == 2048
    out = tmp_path / "eval.json"
    evaluate.main(
        [str(trained_run), "--suite", "flat", "--episodes", "2", "--max-episode-steps", "50",
         "--json", str(out), "--csv", str(tmp_path / "eval.csv"), "--quiet"]
    )  # fmt: skip
    report = json.loads(out.read_text())
    agents = [r["agent"] for r in report["results"]]
    assert agents == ["plan-only", "run/final_model"]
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
    assert report["config_mismatches"] == {"run/final_model": []}
    assert report["suite"] == "flat" and report["seed"] == 0 and "versions" in report
    assert len((tmp_path / "eval.csv").read_text().splitlines()) == 3


def test_checkpoint_acts_through_its_training_interface(trained_run, tmp_path):
    run = _copy(trained_run, tmp_path / "scratch")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["prior"] = "none"  # as if trained from scratch
    cfg_path.write_text(json.dumps(cfg))
    report = evaluate.evaluate([run], suite="flat", episodes=1, max_episode_steps=60)
    assert report["agents"][0]["interface"] == {}
    assert report["agents"][1]["interface"]["prior"] == "none"
    assert report["config_mismatches"] == {"scratch/final_model": []}
    plan, scratch = report["results"]
    assert plan["distance_m"] > 0.05  # walks (the start transfer is 0.6 s of the 1.2 s)
    assert abs(scratch["distance_m"]) < 0.5 * plan["distance_m"]  # nominal pose: stands


def test_checkpoint_on_the_step_adjustment_gets_its_controller_and_baseline(trained_run, tmp_path):
    """Trained on top of the step adjustment: it acts with it, and plan-only+step-adjust runs."""
    run = _copy(trained_run, tmp_path / "sa")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["controller"]["step_adjust"]["enabled"] = True
    cfg_path.write_text(json.dumps(cfg))
    report = evaluate.evaluate([run], suite="flat", episodes=1, max_episode_steps=60)
    names = [a["name"] for a in report["agents"]]
    assert names == ["plan-only", "plan-only+step-adjust", "sa/final_model"]
    assert report["agents"][0]["interface"] == {}
    assert report["agents"][1]["interface"] == {"controller.step_adjust.enabled": True}
    assert report["agents"][2]["interface"]["controller.step_adjust.enabled"] is True
    assert report["config_mismatches"] == {"sa/final_model": []}
    assert [r["agent"] for r in report["results"]] == names
    # the episodes are built with the agent's controller
    sc = evaluate._STATE["scenarios"][0]
    for agent, on in zip(evaluate._STATE["agents"], (False, True, True), strict=True):
        env = make_env(EVAL_ENV, evaluate.episode_overrides(sc, None, 0, agent))
        assert env.unwrapped.config.controller.step_adjust.enabled is on
        env.close()
    # --env-kwargs turn it on for every agent: no second baseline
    report = evaluate.evaluate(
        [run], suite="flat", episodes=1, max_episode_steps=20,
        env_kwargs={"controller.step_adjust.enabled": True},
    )  # fmt: skip
    assert [a["name"] for a in report["agents"]] == ["plan-only", "sa/final_model"]
    assert report["agents"][0]["interface"] == {}


def test_checkpoint_on_the_step_timing_gets_it_and_its_baseline(trained_run, tmp_path):
    """Every step-adjust setting a checkpoint trained with is part of its prior, and of the
    baseline beside it; settings at their defaults are not carried."""
    run = _copy(trained_run, tmp_path / "st")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    sa = cfg["env_config"]["controller"]["step_adjust"]
    sa.update(enabled=True, step_timing=True, timing_lateral=False)
    cfg_path.write_text(json.dumps(cfg))
    report = evaluate.evaluate([run], suite="flat", episodes=1, max_episode_steps=20)
    names = [a["name"] for a in report["agents"]]
    base = "plan-only+step-adjust(step_timing=True,timing_lateral=False)"
    assert names == ["plan-only", base, "st/final_model"]
    want = {
        "controller.step_adjust.enabled": True,
        "controller.step_adjust.step_timing": True,
        "controller.step_adjust.timing_lateral": False,
    }
    assert report["agents"][1]["interface"] == want
    assert {k: v for k, v in report["agents"][2]["interface"].items() if k in want} == want
    assert report["config_mismatches"] == {"st/final_model": []}
    sc = evaluate._STATE["scenarios"][0]
    for agent, on in zip(evaluate._STATE["agents"], (False, True, True), strict=True):
        env = make_env(EVAL_ENV, evaluate.episode_overrides(sc, None, 0, agent))
        sa_cfg = env.unwrapped.config.controller.step_adjust
        assert (sa_cfg.enabled, sa_cfg.step_timing, sa_cfg.timing_lateral) == (on, on, not on)
        env.close()


def test_checkpoint_on_other_controller_settings_gets_them_and_its_baseline(trained_run, tmp_path):
    """Any controller option a checkpoint trained with (here a stabilizer gain) is part of its
    prior: it acts with it, and so does the plan-only baseline beside it."""
    run = _copy(trained_run, tmp_path / "gain")
    cfg_path = run / "config.json"
    cfg = json.loads(cfg_path.read_text())
    cfg["env_config"]["controller"]["stabilizer"]["dcm_gain"] = 4.0
    cfg_path.write_text(json.dumps(cfg))
    report = evaluate.evaluate([run], suite="flat", episodes=1, max_episode_steps=20)
    names = [a["name"] for a in report["agents"]]
    assert names == ["plan-only", "plan-only(stabilizer.dcm_gain=4.0)", "gain/final_model"]
    assert report["agents"][1]["interface"] == {"controller.stabilizer.dcm_gain": 4.0}
    assert report["config_mismatches"] == {"gain/final_model": []}
    sc = evaluate._STATE["scenarios"][0]
    for agent, gain in zip(evaluate._STATE["agents"], (3.0, 4.0, 4.0), strict=True):
        env = make_env(EVAL_ENV, evaluate.episode_overrides(sc, None, 0, agent))
        assert env.unwrapped.config.controller.stabilizer.dcm_gain == gain
        env.close()


def test_baseline_names_list_the_controller_beyond_the_shared_options():
    from agents.evaluation import STEP_ADJUST, baseline_agents

    timing = {"controller.step_adjust.step_timing": True}
    gain = {"controller.stabilizer.dcm_gain": 4.0}
    names = [a.name for a in baseline_agents([{STEP_ADJUST: True, **timing, **gain}, {}])]
    assert names == ["plan-only", "plan-only+step-adjust(stabilizer.dcm_gain=4.0,step_timing=True)"]
    # what --env-kwargs set for every agent is no one's own controller
    shared = {STEP_ADJUST: True, **gain}
    names = [a.name for a in baseline_agents([{**shared, **timing}], shared)]
    assert names == ["plan-only", "plan-only+step-adjust(step_timing=True)"]
    assert [a.name for a in baseline_agents([shared], shared)] == ["plan-only"]
    assert [a.name for a in baseline_agents([shared], shared, step_adjust=False)] == ["plan-only"]


def test_learning_curves_start_at_plan_only(trained_run, tmp_path):
    from agents.curves import load_run, plan_only_eval, plot_learning_curves

    run = load_run(trained_run, "residual")
    # the eval callback's first evaluation is of the untrained policy, one vec step in
    assert run.eval_steps[0] == 2 and run.num_timesteps == 2048
    assert run.eval_survival[0] == 1.0 and run.eval_distance[0] > 3.0  # 20 s at 0.25 m/s
    assert run.train_steps and all(math.isfinite(v) for v in run.train_return)
    plan = plan_only_eval(trained_run)  # the same evaluation episode, zero residual
    assert plan["episodes"] == 2 and plan["survival"] == run.eval_survival[0]
    assert abs(plan["distance_m"] - run.eval_distance[0]) < 0.05
    png = plot_learning_curves([run], tmp_path / "curves.png", plan)
    assert png.stat().st_size > 10_000


def test_curves_each_run_gets_its_own_plan_only_line(trained_run, tmp_path, monkeypatch):
    """--each: plan-only runs once per distinct evaluation setting, each PNG gets its run's."""
    from agents import curves

    other = _copy(trained_run, tmp_path / "other")
    cfg = json.loads((other / "config.json").read_text())
    cfg["env_kwargs"] = {**cfg["env_kwargs"], "vx_range": [0.2, 0.2]}
    atomic_write_json(other / "config.json", cfg)
    same = _copy(trained_run, tmp_path / "same")
    calls: list[str] = []

    def fake(run_dir):
        calls.append(Path(run_dir).name)
        return {"survival": 1.0, "return": 0.0, "distance_m": float(len(calls)), "episodes": 2}

    monkeypatch.setattr(curves, "plan_only_eval", fake)
    out = curves.main([str(trained_run), str(other), str(same), "--plan-only", "--each",
                       "--out", str(tmp_path / "c.png")])  # fmt: skip
    assert calls == ["run", "other"]  # `same` shares the first run's evaluation episodes
    assert [b["distance_m"] for b in out["plan_only_each"]] == [1.0, 2.0, 1.0]
    assert len(list(tmp_path.glob("c_*.png"))) == 3


def test_ship_copies_one_checkpoint(trained_run, tmp_path):
    from agents.checkpoints import find_checkpoint, load_model
    from agents.ship import ship

    with pytest.raises(ValueError, match="max-mb"):
        ship(trained_run, tmp_path / "big", step="2048", max_mb=0.01)
    assert not (tmp_path / "big").exists()
    with pytest.raises(ValueError, match="--step"):
        ship(trained_run, tmp_path / "bad", step="latest")
    out = ship(trained_run, tmp_path / "shipped", step="2048")
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"final_model.zip", "final_model_vecnormalize.pkl", "config.json"} <= names
    assert "eval/evaluations.npz" in names and any(n.startswith("tb/") for n in names)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["shipped_from"]["num_timesteps"] == 2048
    assert 0 < cfg["shipped_from"]["wall_time_s"] < 600
    assert load_model(find_checkpoint(out), "ppo").num_timesteps == 2048


def test_last_checkpoints_are_the_latest_periodic_ones(trained_run, tmp_path):
    from agents.checkpoints import CheckpointError, last_checkpoints

    ckpts = sorted((trained_run / "checkpoints").glob("step_*.zip"))
    assert ckpts, "the smoke run saves periodic checkpoints"
    (last,) = last_checkpoints(trained_run, 1)
    steps = [int(c.stem[5:]) for c in ckpts]
    assert last.stem == f"step_{max(steps)}"
    assert [c.stem for c in last_checkpoints(trained_run, 99)] == [
        f"step_{k}" for k in sorted(steps)
    ]
    with pytest.raises(ValueError, match=r"checkpoints per run\) must be >= 1"):
        last_checkpoints(trained_run, 0)
    with pytest.raises(CheckpointError, match="no periodic checkpoint"):
        last_checkpoints(tmp_path, 1)
    parsed = evaluate.build_parser().parse_args([str(trained_run), "--last", "2"])
    assert parsed.last == 2
    with pytest.raises(SystemExit):
        evaluate.build_parser().parse_args([str(trained_run), "--last", "0"])


def test_workers_give_identical_results(trained_run):
    kw = dict(suite="flat", episodes=3, seed=7, max_episode_steps=40)
    one = evaluate.evaluate([trained_run], workers=1, **kw)
    two = evaluate.evaluate([trained_run], workers=2, **kw)
    assert one["results"] == two["results"]
    assert [r["agent"] for r in one["results"]] == ["plan-only", "run/final_model"]


def test_corrupt_checkpoint_names_the_file(trained_run, tmp_path):
    run = _copy(trained_run, tmp_path / "corrupt")
    zpath = run / "final_model.zip"
    data = zpath.read_bytes()
    with zipfile.ZipFile(zpath) as zf:  # inside policy.pth: the end record left is that of
        cut = zf.getinfo("policy.pth").header_offset + 100  # pytorch_variables.pth (a zip too)
    for size in (len(data) // 2, cut):
        zpath.write_bytes(data[:size])
        with pytest.raises(CheckpointError, match=re.escape(f"{zpath}")):
            evaluate.evaluate([run], episodes=1, max_episode_steps=5)
    run2 = _copy(trained_run, tmp_path / "corrupt_norm")
    npath = run2 / "final_model_vecnormalize.pkl"
    npath.write_bytes(npath.read_bytes()[:100])
    with pytest.raises(CheckpointError, match=re.escape(f"{npath}")):
        evaluate.evaluate([run2], episodes=1, max_episode_steps=5)


def test_action_size_mismatch_and_config_diff(tmp_path):
    run = _untrained_run(
        tmp_path / "plan", {"action": "plan", "plan_zmp_scale": 0.03, "obs_noise": 0.5}
    )
    # forcing another action than the training's: the spaces do not fit
    with pytest.raises(CheckpointError, match=r"final_model.zip.*action_space \(4,\).*\(12,\)"):
        evaluate.evaluate([run], episodes=1, max_episode_steps=5, env_kwargs={"action": "joint"})
    # by default it acts through its training interface (action, scales); what still differs is
    # reported field by field, and what the push scenarios set themselves (push, impulses,
    # ranges, length) is not
    report = evaluate.evaluate([run], suite="push", episodes=1, max_episode_steps=3)
    assert report["agents"][1]["interface"]["plan_zmp_scale"] == 0.03
    (diff,) = report["config_mismatches"]["plan/final_model"]
    assert diff["field"] == "obs_noise"
    assert (diff["trained"], diff["evaluated"]) == (0.5, 0.0)
    assert diff["scenarios"] == ["push-sagittal", "push-lateral"]
    assert len(report["results"]) == 4


def test_resume_continues_steps_and_optimizer(trained_run, tmp_path, monkeypatch):
    from stable_baselines3.common.save_util import load_from_zip_file

    run = _copy(trained_run, tmp_path / "resume")
    _, saved, _ = load_from_zip_file(run / "final_model.zip", device="cpu")
    saved_opt = saved["policy.optimizer"]["state"]
    loaded = {}
    real_load = train.load_model

    def spy(*args, **kwargs):
        model = real_load(*args, **kwargs)
        state = model.policy.optimizer.state_dict()["state"]
        loaded["state"] = {k: {n: t.clone() for n, t in v.items()} for k, v in state.items()}
        return model

    monkeypatch.setattr(train, "load_model", spy)
    train.main(["--resume", str(run), "--total-timesteps", "4096", "--no-progress", "--no-subproc"])
    assert loaded["state"].keys() == saved_opt.keys() and saved_opt
    for k, v in saved_opt.items():
        for name, t in v.items():
            assert np.array_equal(loaded["state"][k][name].numpy(), t.numpy()), (k, name)
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["num_timesteps"] == 4096 and cfg["total_timesteps"] == 4096
    assert len(cfg["resumed"]) == 1
    model = ALGOS["ppo"].load(run / "final_model.zip", device="cpu")
    assert model.num_timesteps == 4096
    _, after, _ = load_from_zip_file(run / "final_model.zip", device="cpu")
    step0 = float(next(iter(saved_opt.values()))["step"])
    step1 = float(next(iter(after["policy.optimizer"]["state"].values()))["step"])
    assert step1 == 2 * step0  # Adam's step count went on from the saved one (one more rollout)
    # the resumed session kept the run's schedule (2 eval episodes, not the default 3) and
    # continued its evaluation log: the untrained policy's point, then the resumed policy's
    assert cfg["schedule"] == {"checkpoint_freq": 2048, "eval_freq": 100000, "eval_episodes": 2}
    ev = np.load(run / "eval" / "evaluations.npz")
    assert ev["results"].shape == (2, 2)
    assert ev["timesteps"][0] < 2048 < ev["timesteps"][1]
    walk = np.load(run / "eval" / "walk.npz", allow_pickle=True)
    assert list(walk["timesteps"]) == list(ev["timesteps"])


def test_untrained_policy_walks_like_plan_only(tmp_path):
    run = _untrained_run(tmp_path / "fresh", {})
    report = evaluate.evaluate([run], suite="flat", episodes=3, max_episode_steps=150)
    base, fresh = report["results"]
    assert fresh["mean_abs_residual"] < 0.05
    assert fresh["survival_rate"] == base["survival_rate"] == 1.0
    assert abs(fresh["distance_m"] - base["distance_m"]) <= 0.1 * base["distance_m"]


def test_unavailable_optional_scenario_is_skipped(monkeypatch):
    def suite(name, *args, **kwargs):
        return [Scenario("flat"), Scenario("rough", overrides={"terrain": "lava"}, optional=True)]

    monkeypatch.setattr(evaluate, "build_suite", suite)
    report = evaluate.evaluate([], suite="all", episodes=1, max_episode_steps=5)
    assert [r["scenario"] for r in report["results"]] == ["flat"]
    (skip,) = report["skipped"]
    assert skip["scenario"] == "rough" and "ValueError" in skip["reason"]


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


def test_push_trace_records_the_push_and_the_touchdowns(trained_run, tmp_path):
    from agents import push_trace

    png, js = tmp_path / "trace.png", tmp_path / "trace.json"
    traces = push_trace.main(
        [str(trained_run), "--direction", "right", "--impulse", "4", "--out", str(png)]
        + ["--json", str(js)]
    )
    assert png.stat().st_size > 10_000 and json.loads(js.read_text()).keys() == traces.keys()
    plan = traces["plan-only"]
    assert plan["termination"] is None  # plan-only survives 4 N·s to the right (docs/results)
    t0, t1, force = plan["push"]
    assert t1 - t0 == pytest.approx(0.1) and np.hypot(*force) * (t1 - t0) == pytest.approx(4.0)
    steps = [(t, foot) for t, foot, _, _ in plan["landings"] if t < t0 + 0.5]
    assert len(steps) >= 4  # the walk before the push alternates feet, one landing per step
    assert all(a[1] != b[1] and b[0] - a[0] > 0.5 for a, b in itertools.pairwise(steps))
    t, err = np.array(plan["t"]), np.array(plan["dcm_error"])
    before, after = np.abs(err[t < t0, 0]).max(), err[(t > t1) & (t < t1 + 0.3), 0].max()
    assert after > 0.02 > before  # the push drives the DCM away from the plan along the push
    trained = next(v for k, v in traces.items() if k != "plan-only")
    for trace in (plan, trained):  # one applied action per traced step, clipped to [-1, 1]
        acts = np.array(trace["action"])
        assert acts.shape[0] == trace["steps"] and np.abs(acts).max() <= 1.0
    assert not np.array(plan["action"]).any() and np.array(trained["action"]).any()
    with pytest.raises(ValueError, match="direction"):
        push_trace.trace_push(PLAN_ONLY, direction="up")


def test_warm_start_hybrid_acts_as_its_joint_source(trained_run, tmp_path):
    """--init-from: at step 0 the hybrid policy outputs the joint policy's action on the joint
    entries (on the same state, through each one's VecNormalize) and exactly 0 on the plan ones."""
    import pickle

    from agents.checkpoints import load_model
    from agents.warm_start import action_index_map, observation_index_map

    run = tmp_path / "hybrid"
    # no training step: the warm start only
    train.main([*_train_args(0), "--run-dir", str(run), "--init-from", str(trained_run),
                "--env-kwargs", "action=hybrid"])  # fmt: skip
    assert json.loads((run / "config.json").read_text())["init_from"].endswith("final_model.zip")
    src = load_model(trained_run / "final_model.zip", "ppo", device="cpu")
    dst = load_model(run / "final_model.zip", "ppo", device="cpu")
    with open(trained_run / "final_model_vecnormalize.pkl", "rb") as f:
        src_norm = pickle.load(f)
    with open(run / "final_model_vecnormalize.pkl", "rb") as f:
        dst_norm = pickle.load(f)
    omap = observation_index_map("joint", "hybrid")
    # the copied statistics, exactly (a 0-step run does not reset, so VecNormalize saw nothing)
    assert dst_norm.obs_rms.count == src_norm.obs_rms.count
    assert np.array_equal(dst_norm.obs_rms.mean[omap], src_norm.obs_rms.mean)
    assert np.array_equal(dst_norm.obs_rms.var[omap], src_norm.obs_rms.var)
    new = np.setdiff1d(np.arange(dst.observation_space.shape[0]), omap)
    assert len(new) == 4 and np.all(dst_norm.obs_rms.var[new] == 1.0)
    assert np.array_equal(action_index_map("joint", "hybrid"), np.arange(12))
    env = gym.make(EVAL_ENV, action="hybrid")
    obs, _ = env.reset(seed=3)
    rng = np.random.default_rng(0)
    for _ in range(5):
        obs, *_ = env.step(0.05 * rng.standard_normal(16))
        normed = np.zeros_like(obs)  # the new entries get no weight: any value will do
        normed[omap] = src_norm.normalize_obs(obs[omap])
        a_src, _ = src.predict(normed[omap], deterministic=True)
        a_dst, _ = dst.predict(normed, deterministic=True)
        np.testing.assert_allclose(a_dst[:12], a_src, atol=1e-5)
        assert np.all(a_dst[12:] == 0.0)
        assert np.abs(a_src).max() > 1e-3  # the source acts: the check is not 0 == 0
    env.close()
    with pytest.raises(ValueError, match="cannot warm-start"):
        action_index_map("hybrid", "joint")


def test_sigterm_saves_a_final_checkpoint(tmp_path):
    """A SIGTERM during training ends it as Ctrl-C does: final model, steps and wall time."""
    import os
    import signal
    import threading

    run = tmp_path / "run"
    args = _train_args(1_000_000)
    timer = threading.Timer(6.0, os.kill, (os.getpid(), signal.SIGTERM))
    timer.start()
    try:
        train.main([*args, "--run-dir", str(run)])
    finally:
        timer.cancel()
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["interrupted"] is True and 0 < cfg["num_timesteps"] < 1_000_000
    assert cfg["wall_time_s"] > 0 and (run / "final_model.zip").exists()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored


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
