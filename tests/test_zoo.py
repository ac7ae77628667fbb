"""rl-zoo3 round trip (the ``zoo`` extra, part of ``dev``): what rl-zoo3 trains with the
project's YAML, evaluate.py evaluates beside plan-only; rl-zoo3's enjoy and its hyperparameter
search run on the env."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = "lipgym/G1Walk-v0"

pytestmark = pytest.mark.slow


def _zoo(*args: str, timeout: int = 240) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", *args], capture_output=True, text=True, timeout=timeout, cwd=ROOT
    )


@pytest.fixture(scope="module")
def zoo_log(tmp_path_factory) -> Path:
    """A 256-step rl-zoo3 PPO run on the registered env, with agents/ppo.yml."""
    log = tmp_path_factory.mktemp("zoo")
    out = _zoo(
        "rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "lipgym",
        "--conf-file", str(ROOT / "agents" / "ppo.yml"), "-n", "256", "-f", str(log),
        "--eval-freq", "-1", "--seed", "0",
        "--hyperparams", "n_envs:1", "n_steps:128", "batch_size:64",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    return log


def _run(log: Path) -> Path:
    return log / "ppo" / "lipgym-G1Walk-v0_1"


def _evaluate(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "evaluate.py", *args, "--suite", "flat", "--episodes", "1",
         "--max-episode-steps", "50", "--workers", "1", "--quiet"],
        capture_output=True, text=True, cwd=ROOT,
    )  # fmt: skip


def test_rl_zoo3_trains_the_registered_env(zoo_log):
    from stable_baselines3 import PPO

    run = _run(zoo_log)
    model = PPO.load(run / "lipgym-G1Walk-v0.zip", device="cpu")
    assert model.num_timesteps >= 256
    assert model.observation_space.shape == (72,) and model.action_space.shape == (12,)
    assert (run / "lipgym-G1Walk-v0" / "vecnormalize.pkl").is_file()  # the YAML's normalize


def test_evaluate_takes_an_rl_zoo3_run_beside_plan_only(zoo_log, tmp_path):
    run = _run(zoo_log)
    refused = _evaluate(str(run))  # its files are pickles: refused without the user's word
    assert refused.returncode == 2 and "--trust-pickle" in refused.stderr
    for target in (run, run / "lipgym-G1Walk-v0.zip"):
        out = tmp_path / f"{target.name}.json"
        done = _evaluate(str(target), "--trust-pickle", "--json", str(out))
        assert done.returncode == 0, done.stderr[-2000:]
        report = json.loads(out.read_text())
        assert [r["agent"] for r in report["results"]] == ["plan-only", "lipgym-G1Walk-v0_1"]
        zoo = report["agents"][1]
        assert zoo["env"] == ENV and zoo["vecnormalize"].endswith("vecnormalize.pkl")
        assert report["config_mismatches"]["lipgym-G1Walk-v0_1"] == []
        assert report["results"][1]["mean_abs_residual"] > 0.0  # its own policy acted


def test_a_converted_rl_zoo3_run_needs_no_trust(zoo_log, tmp_path):
    run = shutil.copytree(_run(zoo_log), tmp_path / "converted")
    refused = _zoo("agents.tools.convert", str(run))
    assert refused.returncode == 2 and "--trust-pickle" in refused.stderr
    assert _zoo("agents.tools.convert", str(run), "--trust-pickle").returncode == 0
    assert (run / "lipgym-G1Walk-v0.safetensors").is_file()
    done = _evaluate(str(run))
    assert done.returncode == 0, done.stderr[-2000:]


def test_an_unknown_folder_layout_says_what_was_looked_for(tmp_path):
    (tmp_path / "model.zip").write_bytes(b"not a checkpoint")
    out = _evaluate(str(tmp_path))
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "neither a train.py run" in out.stderr and "args.yml" in out.stderr


def test_rl_zoo3_enjoy_runs_the_trained_policy(zoo_log):
    out = _zoo(
        "rl_zoo3.enjoy", "--algo", "ppo", "--env", ENV, "--gym-packages", "lipgym",
        "-f", str(zoo_log), "--exp-id", "1", "--no-render", "-n", "50",
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert "Loading running average" in out.stdout


def test_rl_zoo3_hyperparameter_search_runs_two_trials(tmp_path):
    out = _zoo(
        "rl_zoo3.train", "--algo", "ppo", "--env", ENV, "--gym-packages", "lipgym",
        "--conf-file", str(ROOT / "agents" / "ppo.yml"), "-optimize", "--n-trials", "2",
        "--n-jobs", "1", "-n", "256", "--n-evaluations", "1", "--eval-episodes", "1",
        "--sampler", "random", "--pruner", "none", "-f", str(tmp_path), "--seed", "0",
        "--hyperparams", "n_envs:1", "--env-kwargs", "max_episode_steps:100",
        timeout=400,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stderr.count("finished with value") == 2, out.stderr[-2000:]
