"""The env trains under rl-zoo3 unchanged (the ``zoo`` extra, part of ``dev``), with the
project's YAML."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow


def test_rl_zoo3_trains_the_registered_env(tmp_path):
    from stable_baselines3 import PPO

    cmd = [
        sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "lipgym/G1Walk-v0",
        "--gym-packages", "lipgym", "--conf-file", str(ROOT / "agents" / "ppo.yml"),
        "-n", "256", "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0",
        "--hyperparams", "n_envs:1", "n_steps:128", "batch_size:64",
    ]  # fmt: skip
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    run = tmp_path / "ppo" / "lipgym-G1Walk-v0_1"
    model = PPO.load(run / "lipgym-G1Walk-v0.zip", device="cpu")
    assert model.num_timesteps >= 256
    assert model.observation_space.shape == (72,) and model.action_space.shape == (12,)
    assert (run / "lipgym-G1Walk-v0" / "vecnormalize.pkl").is_file()  # the YAML's normalize
