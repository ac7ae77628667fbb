"""``python train.py`` as a user types it, on every env stack it can build: the batched vector
env (the default), ``--vec-env subproc`` and ``dummy``, ``--n-envs``, ``--algo sac``,
``--resume``, ``--init-from``, with and without VecNormalize. Each run's schedule holds at
least one evaluation after the first and one periodic checkpoint, so the evaluation callback's
VecNormalize sync runs on the training env's own stack.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from agents.training.vec_env import check_same_stack, make_vec_env, wrapper_stack

pytestmark = pytest.mark.slow  # training runs

ROOT = Path(__file__).resolve().parents[1]
#: one PPO rollout on 2 envs (2,048 steps): evaluations at the start, at 1,024 and 2,048
#: steps, checkpoints at 1,024 and 2,048; 100-step episodes keep the evaluations short
SCHEDULE = [
    "--n-envs", "2", "--total-timesteps", "2048", "--checkpoint-freq", "1024",
    "--eval-freq", "1024", "--eval-episodes", "2", "--no-progress",
]  # fmt: skip
SHORT = ["--env-kwargs", "max_episode_steps=100"]


def train(*args: str) -> subprocess.CompletedProcess:
    """``python train.py ARGS`` in the repository root; fails the test with its output unless
    it exits 0."""
    proc = subprocess.run(
        [sys.executable, "train.py", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=280,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def check_finished_run(run: Path, steps: int, evaluations: int, normalized: bool = True) -> dict:
    """The run ended ``finished`` at ``steps`` with ``evaluations`` evaluation rows, a best
    model and a periodic checkpoint, each with its VecNormalize where the run normalizes."""
    cfg = json.loads((run / "config.json").read_text())
    assert cfg["status"] == "finished", cfg.get("crash")
    assert cfg["num_timesteps"] == steps
    ev = np.load(run / "eval" / "evaluations.npz")
    assert ev["results"].shape == (evaluations, 2)
    assert np.all(np.isfinite(ev["results"])) and np.all(ev["ep_lengths"] > 0)
    saved = [run / "final_model.zip", run / "best" / "best_model.zip"]
    saved += sorted((run / "checkpoints").glob("step_*.zip"))
    assert len(saved) >= 3, saved
    for path in saved:
        assert path.exists() and path.with_suffix(".safetensors").exists(), path
        norm = path.with_name(f"{path.stem}_vecnormalize.pkl")
        assert norm.exists() == normalized, norm
    return cfg


@pytest.fixture(scope="module")
def batched_run(tmp_path_factory) -> Path:
    """The default vec env (the batched one), 2 envs."""
    run = tmp_path_factory.mktemp("batched") / "run"
    train(*SCHEDULE, *SHORT, "--seed", "1", "--run-dir", str(run))
    return run


def test_default_vec_env_evaluates_and_checkpoints(batched_run):
    cfg = check_finished_run(batched_run, 2048, evaluations=3)
    assert "--vec-env" not in cfg["command"]  # the default stack
    assert (batched_run / "checkpoints" / "step_1024.zip").exists()


def test_resume_of_the_default_vec_env(batched_run, tmp_path):
    import shutil

    run = Path(shutil.copytree(batched_run, tmp_path / "resumed"))
    train("--resume", str(run), "--total-timesteps", "4096", "--no-progress")
    cfg = check_finished_run(run, 4096, evaluations=6)
    assert len(cfg["resumed"]) == 1


def test_init_from_on_the_default_vec_env(batched_run, tmp_path):
    run = tmp_path / "warm"
    train(*SCHEDULE, *SHORT, "action=hybrid", "--run-dir", str(run),
          "--init-from", str(batched_run))  # fmt: skip
    cfg = check_finished_run(run, 2048, evaluations=3)
    assert cfg["init_from"].endswith("final_model.zip")


@pytest.mark.parametrize(
    "extra",
    [
        ["--vec-env", "subproc"],
        ["--vec-env", "dummy"],
        ["--n-envs", "1"],
        ["--algo", "sac"],
    ],
    ids=["subproc", "dummy", "one-env", "sac"],
)
def test_every_env_stack_evaluates_and_checkpoints(extra, tmp_path):
    run = tmp_path / "run"
    train(*SCHEDULE, *SHORT, *extra, "--run-dir", str(run))
    check_finished_run(run, 2048, evaluations=3)


def test_without_normalization(tmp_path):
    conf = tmp_path / "ppo_raw.yml"
    text = (ROOT / "agents" / "ppo.yml").read_text()
    lines = [line for line in text.splitlines() if not line.strip().startswith("normalize:")]
    conf.write_text("\n".join(lines) + "\n")
    for kind in ("batched", "subproc"):
        run = tmp_path / kind
        train(*SCHEDULE, *SHORT, "--vec-env", kind, "--conf-file", str(conf),
              "--run-dir", str(run))  # fmt: skip
        cfg = check_finished_run(run, 2048, evaluations=3, normalized=False)
        assert not cfg["hyperparams"].get("normalize")


def test_a_stack_mismatch_is_named_before_training():
    from stable_baselines3.common.vec_env import VecNormalize

    train_env = VecNormalize(make_vec_env("lipgym/G1Walk-v0", 1, 0, kind="batched"))
    eval_env = VecNormalize(make_vec_env("lipgym/G1Walk-v0", 1, 0, kind="dummy"))
    try:
        assert wrapper_stack(train_env) == ["VecNormalize", "VecMonitor"]
        with pytest.raises(ValueError, match="VecNormalize > VecMonitor, evaluation VecNormalize"):
            check_same_stack(train_env, eval_env)
        check_same_stack(eval_env, VecNormalize(make_vec_env("lipgym/G1Walk-v0", 1, 5)))
    finally:
        train_env.close()
        eval_env.close()
