"""Training studies (``python -m agents.study``): the study file's checks, and a two-trial study
of a few hundred env steps on the tests' Ray head, its driver killed mid-run and the study
resumed to the end."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest
import yaml
from raytools import ENV, REPO, descendants, run

from agents.study.config import load_study, trial_argv, trial_name
from lipgym.errors import ConfigError

EXAMPLE = REPO / "agents" / "study" / "example.yml"


def _study(tmp_path, **changes) -> object:
    raw = yaml.safe_load(EXAMPLE.read_text())
    for key, value in changes.items():
        if isinstance(value, dict) and isinstance(raw.get(key), dict):
            raw[key] = {**raw[key], **value}
        else:
            raw[key] = value
    path = tmp_path / "study.yml"
    path.write_text(yaml.safe_dump(raw))
    return path


def test_the_example_stands_for_two_trials_with_their_train_options(tmp_path):
    spec = load_study(EXAMPLE)
    trials = spec.trials()
    assert trials == [{"seed": 0, "learning_rate": 3e-4}, {"seed": 1, "learning_rate": 3e-4}]
    assert trial_name(trials[0]) == "seed0_learning-rate0.0003"
    argv = trial_argv(spec, trials[1], tmp_path)
    assert argv[argv.index("--seed") + 1] == "1" and "--no-subproc" in argv
    assert json.loads(argv[argv.index("--env-kwargs") + 1]) == {"max_episode_steps": 100}


@pytest.mark.parametrize(
    ("changes", "named"),
    [
        ({"seeds": []}, "seeds"),
        ({"grid": {"learning_rat": [1e-4]}}, "learning_rat"),
        ({"hyperparams": {"n_stepz": 8}}, "n_stepz"),
        ({"train": {"total_timestep": 5}}, "total_timestep"),
        ({"train": {"seed": 5}}, "seed"),
        ({"train": {"n_envs": 0}}, "n-envs"),
        ({"algo": "dqn"}, "algo"),
        ({"colour": "red"}, "colour"),
        ({"env": "lipgym/NoSuch-v0"}, "NoSuch"),
    ],
)
def test_a_bad_study_file_names_the_field(tmp_path, changes, named):
    with pytest.raises(ConfigError, match=named):
        load_study(_study(tmp_path, **changes))


def test_a_bad_study_file_is_exit_2(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "agents.study", str(_study(tmp_path, seeds=[]))],
        cwd=REPO, env=ENV, capture_output=True, text=True,
    )  # fmt: skip
    assert res.returncode == 2 and "seeds" in res.stderr


def _wait(predicate, timeout_s: float, what: str) -> None:
    end = time.monotonic() + timeout_s
    while not predicate():
        assert time.monotonic() < end, f"timed out waiting for {what}"
        time.sleep(0.2)


def test_a_two_trial_study_on_the_head_resumes_after_its_driver_is_killed(ray_head, tmp_path):
    """Both trials run on the head; the study's driver is SIGKILLed once a run has saved a
    periodic checkpoint; ``--resume`` finishes the study, the interrupted runs continued from
    their checkpoints (not started again), and the summary has both."""
    cfg = _study(tmp_path, train={"total_timesteps": 512, "eval_freq": 512})
    out = tmp_path / "study"
    cmd = [sys.executable, "-m", "agents.study", str(cfg), "--out", str(out)]
    cmd += ["--ray", ray_head.address]
    log = tmp_path / "driver.log"
    with open(log, "w") as fh:
        driver = subprocess.Popen(
            cmd, cwd=REPO, env=ENV, stdout=fh, stderr=subprocess.STDOUT, start_new_session=True
        )
    try:
        _wait(lambda: any(out.glob("runs/*/checkpoints/step_*.zip")), 180, "a checkpoint")
    finally:
        os.killpg(driver.pid, signal.SIGKILL)
        driver.wait()

    def trainings() -> list[int]:  # the trials' train.py processes still running on the head
        return [
            pid for pid in descendants(ray_head.process.pid) if b"agents.training" in _cmdline(pid)
        ]

    _wait(lambda: not trainings(), 120, "the killed study's trainings to end")
    assert (out / "tune").is_dir() and not (out / "summary.json").exists()
    res = run(["-m", "agents.study", str(cfg), "--out", str(out), "--ray", ray_head.address,
               "--resume"])  # fmt: skip
    assert "study summary" in res.stdout and "Trial status" in res.stdout  # Tune's table too
    rows = json.loads((out / "summary.json").read_text())["trials"]
    assert [r["seed"] for r in rows] == [0, 1]
    assert all(r["status"] == "finished" and r["num_timesteps"] >= 512 for r in rows)
    assert all(r["eval_return"] is not None and r["wall_time_s"] > 0 for r in rows)
    assert any(r["resumed"] >= 1 for r in rows), "no run was resumed from its checkpoint"
    assert (out / "runs" / rows[0]["trial"] / "hyperparams.yml").exists()


def _cmdline(pid: int) -> bytes:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as fh:
            return fh.read()
    except OSError:
        return b""


def test_a_study_folder_is_not_overwritten_and_resume_needs_one(tmp_path):
    out = tmp_path / "study"
    (out / "tune").mkdir(parents=True)
    cmd = [sys.executable, "-m", "agents.study", str(EXAMPLE), "--out"]
    res = subprocess.run([*cmd, str(out)], cwd=REPO, env=ENV, capture_output=True, text=True)
    assert res.returncode == 2 and "--resume" in res.stderr
    res = subprocess.run(
        [*cmd, str(tmp_path / "none"), "--resume"], cwd=REPO, env=ENV, capture_output=True,
        text=True,
    )  # fmt: skip
    assert res.returncode == 2 and "no study" in res.stderr
