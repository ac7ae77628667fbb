"""Bad input fails loudly and clearly: typed errors, argparse-level CLI errors (exit 2), an
unreadable VecNormalize, a real import bug in the envs; and evaluate.py reports progress."""

from __future__ import annotations

import pickle
import subprocess
import sys
from pathlib import Path

import pytest
from runtools import copy_run

from agents.evaluation import cli as evaluate_cli
from agents.evaluation import runner
from agents.training.checkpoints import find_checkpoint, load_vecnormalize, read_vecnormalize
from lipgym.envs import make_config
from lipgym.errors import CheckpointError, ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_errors_are_typed_and_still_value_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown option 'bogus'"):
        make_config(None, bogus=1)
    with pytest.raises(ConfigError, match=r"residual_scale must be in \[0.0, 1.0\]"):
        make_config(None, residual_scale=2.0)
    with pytest.raises(ConfigError, match="dcm_gain"):
        make_config(None, **{"controller.stabilizer.dcm_gain": -1.0})
    with pytest.raises(CheckpointError, match="does not exist"):
        find_checkpoint(tmp_path / "nowhere")
    assert issubclass(ConfigError, ValueError) and issubclass(CheckpointError, ValueError)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--episodes", "0"], "argument --episodes: must be an integer in [1, 10000]"),
        (["--episodes", "many"], "argument --episodes: must be an integer"),
        (["--workers", "0"], "argument --workers: must be an integer in [1, 256]"),
        (["--max-episode-steps", "0"], "argument --max-episode-steps: must be an integer >= 1"),
        (["--env-kwargs", "residual_scale"], "is not key=value"),
        (["--env-kwargs", '{"residual_scale": 0.1'], "not valid JSON"),
        (["--env-kwargs", "[1, 2]"], "is not key=value"),
        (["--env-kwargs", "no_such_option=3"], "unknown option 'no_such_option'"),
        (["--env-kwargs", "residual_scale=7"], "residual_scale must be in [0.0, 1.0]"),
        (["--env-kwargs", "controller=fastest"], "controller preset must be one of"),
        (["--suite", "flat,stairs"], "unknown suite(s) ['stairs']"),
        (["--plan-only", "checkpoints/residual-ppo"], "--plan-only evaluates no checkpoint"),
    ],
)
def test_bad_evaluation_options_exit_2(argv, words, capsys):
    with pytest.raises(SystemExit) as exc:
        evaluate_cli.main(argv)
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert words in err, err


def test_evaluate_script_exits_2_with_the_message(tmp_path):
    """The script itself: no traceback, the error, exit status 2."""
    out = subprocess.run(
        [sys.executable, "evaluate.py", "--workers", "0"], capture_output=True, text=True, cwd=ROOT
    )
    assert out.returncode == 2 and "Traceback" not in out.stderr
    assert "argument --workers: must be an integer in [1, 256]" in out.stderr
    missing = subprocess.run(
        [sys.executable, "evaluate.py", str(tmp_path / "nowhere"), "--suite", "flat"],
        capture_output=True,
        text=True,
        cwd=ROOT,
    )
    assert missing.returncode == 2 and "Traceback" not in missing.stderr
    assert "does not exist" in missing.stderr


@pytest.mark.parametrize(
    ("content", "words"),
    [
        (b"\x00garbage, not a pickle", "cannot read VecNormalize .*not a readable pickle"),
        (pickle.dumps({"obs_rms": None}), "cannot read VecNormalize .*holds a dict"),
        (b"", "cannot read VecNormalize .*not a readable pickle"),
    ],
)
def test_an_unreadable_vecnormalize_says_so(trained_run, tmp_path, content, words):
    run = copy_run(trained_run, tmp_path / "garbage")
    npath = run / "final_model_vecnormalize.pkl"
    npath.write_bytes(content)
    with pytest.raises(CheckpointError, match=words):
        read_vecnormalize(npath)
    with pytest.raises(CheckpointError, match=words) as exc:
        load_vecnormalize(run / "final_model.zip", None)
    assert str(npath) in str(exc.value) and "does not fit" not in str(exc.value)


def test_a_vecnormalize_of_another_env_does_not_fit(trained_run):
    """A readable VecNormalize for another observation size: "does not fit", naming the file."""
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = DummyVecEnv([lambda: gym.make("lipgym/G1Walk-v0", action="hybrid")])  # 76 obs
    with pytest.raises(CheckpointError, match=r"final_model_vecnormalize\.pkl does not fit"):
        load_vecnormalize(trained_run / "final_model.zip", venv)
    venv.close()


def _import_lipgym(prelude: str) -> subprocess.CompletedProcess:
    code = f"{prelude}\nimport lipgym, gymnasium as gym\nprint('lipgym/G1Walk-v0' in gym.registry)"
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)


def test_import_lipgym_hides_only_a_missing_env_dependency():
    """Without mujoco, ``import lipgym`` works and registers nothing; an ImportError from a
    bug inside the envs is raised, not turned into "environment doesn't exist"."""
    missing = _import_lipgym("import sys; sys.modules['mujoco'] = None")
    assert missing.returncode == 0, missing.stderr
    assert missing.stdout.strip() == "False"
    bug = _import_lipgym(
        "import importlib.abc, sys\n"
        "class Bug(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name == 'lipgym.envs.reward':\n"
        "            raise ImportError('cannot import name RewardTerms (a bug)')\n"
        "sys.meta_path.insert(0, Bug())"
    )
    assert bug.returncode != 0 and "cannot import name RewardTerms (a bug)" in bug.stderr
    assert _import_lipgym("").stdout.strip() == "True"


def test_evaluation_reports_progress(capsys):
    runner.evaluate([], suite="flat", episodes=2, max_episode_steps=5, progress=True)
    err = capsys.readouterr().err
    assert "evaluate: 2/2 episodes" in err and "ETA" in err
    runner.evaluate([], suite="flat", episodes=1, max_episode_steps=5, progress=False)
    assert "evaluate:" not in capsys.readouterr().err
