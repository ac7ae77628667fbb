"""Helpers of the training and evaluation tests: the smoke run's options, run directories."""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym

from agents.evaluation import EVAL_ENV, config_as_json
from agents.training.checkpoints import ALGOS, atomic_write_json, save_checkpoint
from agents.training.hyperparams import load_hyperparams
from lipgym.envs import make_config

#: a 2048-step training run, 2 envs in one process, no progress bar
TRAIN_ARGS = [
    "--env", EVAL_ENV, "--total-timesteps", "2048", "--n-envs", "2", "--checkpoint-freq", "2048",
    "--eval-freq", "100000", "--eval-episodes", "2", "--no-progress", "--no-subproc",
]  # fmt: skip


def train_args(total: int) -> list[str]:
    """TRAIN_ARGS with another ``--total-timesteps``."""
    i = TRAIN_ARGS.index("--total-timesteps") + 1
    return [*TRAIN_ARGS[:i], str(total), *TRAIN_ARGS[i + 1 :]]


def copy_run(run: Path, dst: Path) -> Path:
    """A copy of the run directory ``run`` at ``dst``."""
    shutil.copytree(run, dst)
    return dst


def untrained_run(path: Path, env_kwargs: dict, seed: int = 0) -> Path:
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
        "env_config": config_as_json(
            make_config(None, **{**gym.spec(EVAL_ENV).kwargs, **env_kwargs})
        ),
        "hyperparams": hp,
    }
    atomic_write_json(path / "config.json", cfg)
    venv.close()
    return path
