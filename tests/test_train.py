"""train.py's library end to end: the run directory, resume, warm start, SIGTERM, a crash,
and the research tools on a run (curves, ship, push trace).

The training run is shared (``trained_run`` in conftest.py).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import shutil
import signal
import threading
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from runtools import copy_run, train_args

from agents.evaluation import EVAL_ENV, PLAN_ONLY
from agents.evaluation import cli as evaluate_cli
from agents.training import cli as train_cli
from agents.training.checkpoints import ALGOS, atomic_write_json
from lipgym.control import controller_preset
from lipgym.envs import make_config

pytestmark = pytest.mark.slow  # training runs


def test_learning_curves_start_at_plan_only(trained_run, tmp_path):
    from agents.tools.curves import load_run, plan_only_eval, plot_learning_curves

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
    from agents.tools import curves

    other = copy_run(trained_run, tmp_path / "other")
    cfg = json.loads((other / "config.json").read_text())
    cfg["env_kwargs"] = {**cfg["env_kwargs"], "vx_range": [0.2, 0.2]}
    atomic_write_json(other / "config.json", cfg)
    same = copy_run(trained_run, tmp_path / "same")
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
    from agents.tools.ship import ship
    from agents.training.checkpoints import find_checkpoint
    from agents.training.safe_checkpoint import load_safe

    with pytest.raises(ValueError, match="max-mb"):
        ship(trained_run, tmp_path / "big", step="2048", max_mb=0.01)
    assert not (tmp_path / "big").exists()
    with pytest.raises(ValueError, match="--step"):
        ship(trained_run, tmp_path / "bad", step="latest")
    out = ship(trained_run, tmp_path / "shipped", step="2048")
    names = {p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file()}
    assert {"final_model.safetensors", "final_model.json", "config.json"} <= names
    assert not any(n.endswith((".zip", ".pkl")) for n in names)  # no pickle is shipped
    assert "eval/evaluations.npz" in names and not any(n.startswith("tb/") for n in names)
    # no event files shipped, the same learning curves: the training return as JSON
    from agents.tools.curves import load_run

    shipped, source = load_run(out), load_run(trained_run)
    assert shipped.train_steps and shipped.train_steps == source.train_steps
    assert shipped.train_return == source.train_return
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["shipped_from"]["num_timesteps"] == 2048
    assert 0 < cfg["shipped_from"]["wall_time_s"] < 600
    assert find_checkpoint(out) == out / "final_model.safetensors"
    assert load_safe(find_checkpoint(out)).num_timesteps == 2048


def test_last_checkpoints_are_the_latest_periodic_ones(trained_run, tmp_path):
    from agents.training.checkpoints import CheckpointError, last_checkpoints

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
    parsed = evaluate_cli.build_parser().parse_args([str(trained_run), "--last", "2"])
    assert parsed.last == 2
    with pytest.raises(SystemExit):
        evaluate_cli.build_parser().parse_args([str(trained_run), "--last", "0"])


def test_resume_continues_steps_and_optimizer(trained_run, tmp_path, monkeypatch):
    from stable_baselines3.common.save_util import load_from_zip_file

    run = copy_run(trained_run, tmp_path / "resume")
    # as if trained while the registered envs walked on the classic controller: its env id and
    # env kwargs name none, only the stored config holds it; the resumed run keeps it
    cfg = json.loads((run / "config.json").read_text())
    classic = json.loads(json.dumps(dataclasses.asdict(controller_preset("classic"))))
    cfg["env_config"]["controller"] = classic
    atomic_write_json(run / "config.json", cfg)
    _, saved, _ = load_from_zip_file(run / "final_model.zip", device="cpu")
    saved_opt = saved["policy.optimizer"]["state"]
    loaded = {}
    real_load = train_cli.load_model

    def spy(*args, **kwargs):
        model = real_load(*args, **kwargs)
        state = model.policy.optimizer.state_dict()["state"]
        loaded["state"] = {k: {n: t.clone() for n, t in v.items()} for k, v in state.items()}
        return model

    monkeypatch.setattr(train_cli, "load_model", spy)
    built = []
    real_vec = train_cli.make_vec_env

    def vec_spy(env_id, n_envs, seed, env_kwargs, **kwargs):
        built.append(make_config(None, **{**gym.spec(env_id).kwargs, **env_kwargs}).controller)
        return real_vec(env_id, n_envs, seed, env_kwargs, **kwargs)

    monkeypatch.setattr(train_cli, "make_vec_env", vec_spy)
    train_cli.main(
        ["--resume", str(run), "--total-timesteps", "4096", "--no-progress", "--no-subproc"]
    )
    assert built and all(c == controller_preset("classic") for c in built)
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
    # the resumed part kept the run's schedule (2 eval episodes, not the default 3) and
    # continued its evaluation log: the untrained policy's point, then the resumed policy's
    assert cfg["schedule"] == {"checkpoint_freq": 2048, "eval_freq": 100000, "eval_episodes": 2}
    ev = np.load(run / "eval" / "evaluations.npz")
    assert ev["results"].shape == (2, 2)
    assert ev["timesteps"][0] < 2048 < ev["timesteps"][1]
    walk = np.load(run / "eval" / "walk.npz", allow_pickle=True)
    assert list(walk["timesteps"]) == list(ev["timesteps"])


def test_warm_start_hybrid_acts_as_its_joint_source(trained_run, tmp_path):
    """--init-from: at step 0 the hybrid policy outputs the joint policy's action on the joint
    entries (on the same state, through each one's VecNormalize) and exactly 0 on the plan ones."""
    import pickle

    from agents.training.checkpoints import load_model
    from agents.training.warm_start import action_index_map, observation_index_map

    run = tmp_path / "hybrid"
    # no training step: the warm start only
    train_cli.main([*train_args(0), "--run-dir", str(run), "--init-from", str(trained_run),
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


def _when_running(run: Path, then, timeout_s: float = 240.0) -> threading.Thread:
    """A thread that waits for the run's "training started" signal (``status: "running"`` in
    its config.json, written just before ``learn()``), then calls ``then``."""

    def wait() -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                if json.loads((run / "config.json").read_text()).get("status") == "running":
                    then()
                    return
            except (OSError, ValueError):
                pass  # not written yet
            time.sleep(0.05)

    thread = threading.Thread(target=wait, daemon=True)
    thread.start()
    return thread


def test_sigterm_saves_a_final_checkpoint(tmp_path):
    """A SIGTERM during training ends it as Ctrl-C does: final model, steps and wall time."""
    run = tmp_path / "run"

    def term() -> None:
        time.sleep(1.0)  # into the first rollout (an env step takes a few ms)
        os.kill(os.getpid(), signal.SIGTERM)

    thread = _when_running(run, term)
    train_cli.main([*train_args(1_000_000), "--run-dir", str(run)])
    thread.join(timeout=5)
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["interrupted"] is True and cfg["status"] == "interrupted"
    assert 0 < cfg["num_timesteps"] < 1_000_000
    assert cfg["wall_time_s"] > 0 and (run / "final_model.zip").exists()
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # restored


def test_a_crash_in_learn_is_recorded_not_finished(tmp_path, monkeypatch):
    """learn() raising: the run is recorded as crashed with the exception, no final model is
    written, and find_checkpoint never takes the crashed model (or an older final one)."""
    from stable_baselines3.common.callbacks import BaseCallback

    from agents.training.checkpoints import find_checkpoint
    from lipgym.errors import CheckpointError

    class Boom(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps >= 64:
                raise RuntimeError("simulated failure in a rollout")
            return True

    monkeypatch.setattr(train_cli, "WalkMetricsCallback", Boom)
    run = tmp_path / "crash"
    with pytest.raises(RuntimeError, match="simulated failure"):
        train_cli.main([*train_args(4096), "--run-dir", str(run)])
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["status"] == "crashed" and "finished" not in cfg
    assert "RuntimeError: simulated failure in a rollout" in cfg["crash"]["error"]
    assert "Boom" in cfg["crash"]["traceback"] or "_on_step" in cfg["crash"]["traceback"]
    assert not (run / "final_model.zip").exists() and (run / "crashed_model.zip").exists()
    for latest in (False, True):  # the untrained policy's evaluation saved the best model
        assert find_checkpoint(run, latest=latest) == run / "best" / "best_model.zip"
    shutil.rmtree(run / "best")
    for latest in (False, True):
        with pytest.raises(CheckpointError, match=r"crashed \(RuntimeError: simulated failure"):
            find_checkpoint(run, latest=latest)


def test_a_crashed_resumed_run_keeps_no_final_model(trained_run, tmp_path):
    """A run that finished, was resumed and crashed: its old final_model.zip is not final."""
    from agents.training.checkpoints import find_checkpoint
    from agents.training.run_config import mark_crashed

    run = copy_run(trained_run, tmp_path / "resumed-crash")
    assert find_checkpoint(run).name == "final_model.zip"
    cfg = json.loads((run / "config.json").read_text())
    mark_crashed(cfg, RuntimeError("later part failed"))
    atomic_write_json(run / "config.json", cfg)
    picked = find_checkpoint(run)
    assert picked.name != "final_model.zip" and picked.exists()
    assert find_checkpoint(run, latest=True).name == "step_2048.zip"


def test_resume_without_its_vecnormalize_is_an_error(trained_run, tmp_path):
    """--resume of a run trained with VecNormalize whose pickle is gone: an error naming the
    file, not a silent continuation on raw observations."""
    from lipgym.errors import CheckpointError

    run = copy_run(trained_run, tmp_path / "no-norm")
    (run / "final_model_vecnormalize.pkl").unlink()
    with pytest.raises(CheckpointError, match=r"final_model_vecnormalize\.pkl is missing"):
        train_cli.main(
            ["--resume", str(run), "--total-timesteps", "4096", "--no-progress", "--no-subproc"]
        )


def test_bad_training_options_exit_2(capsys):
    for argv, words in (
        (["--env-kwargs", "residual_scale"], "not key=value"),
        (["--env-kwargs", "bogus_option=1"], "unknown option 'bogus_option'"),
        (["--env-kwargs", '{"residual_scale": '], "not valid JSON"),
        (["--n-envs", "0"], "integer in [1, 256]"),
        (["--env", "lipgym/NoSuchEnv-v0"], "--env"),
        (["--update-threads", "0"], "integer in [1, 256]"),
    ):
        with pytest.raises(SystemExit) as exc:
            train_cli.main(argv)
        assert exc.value.code == 2
        assert words in capsys.readouterr().err, argv


def test_updates_run_on_their_own_threads_and_rollouts_on_one():
    """UpdateThreadsCallback: the rollouts (env steps, policy calls) on ``rollout_threads``,
    the gradient updates on ``update_threads``, and ``rollout_threads`` again at the end."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env

    from agents.training.callbacks import UpdateThreadsCallback

    seen = {"step": set(), "train": set()}

    class Recorder(gym.Wrapper):
        def step(self, action):
            seen["step"].add(torch.get_num_threads())
            return super().step(action)

    before = torch.get_num_threads()
    try:
        venv = sb3_make_vec_env("CartPole-v1", n_envs=2, seed=0, wrapper_class=Recorder)
        model = PPO("MlpPolicy", venv, n_steps=32, batch_size=32, n_epochs=1, seed=0)
        train = model.train

        def recorded_train():
            seen["train"].add(torch.get_num_threads())
            train()

        model.train = recorded_train
        model.learn(192, callback=UpdateThreadsCallback(1, 2))
        assert seen == {"step": {1}, "train": {2}}
        assert torch.get_num_threads() == 1
    finally:
        torch.set_num_threads(before)
    for bad in (0, 257, 1.5):
        with pytest.raises(ValueError, match="update_threads must be an int in"):
            UpdateThreadsCallback(1, bad)


def test_push_trace_records_the_push_and_the_touchdowns(trained_run, tmp_path):
    from agents.tools import push_trace

    png, js = tmp_path / "trace.png", tmp_path / "trace.json"
    traces = push_trace.main(
        [str(trained_run), "--direction", "right", "--impulse", "4", "--out", str(png)]
        + ["--json", str(js), "--env-kwargs", "controller=classic"]
    )
    assert png.stat().st_size > 10_000 and json.loads(js.read_text()).keys() == traces.keys()
    plan = traces["plan-only"]
    assert plan["termination"] is None  # classic plan-only survives 4 N·s to the right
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
