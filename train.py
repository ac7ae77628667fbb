"""Train a residual policy on top of the analytical walking controller with stable-baselines3.

    python train.py [--env lipgym/G1WalkPush-v0] [--algo ppo|sac] [--total-timesteps N]
        [--n-envs N] [--seed S] [--run-dir DIR] [--resume RUN_DIR] [--env-kwargs JSON|k=v ...]

A thin command line over :mod:`agents.training` (``python train.py --help``; the run
directory's layout: :mod:`agents.training.cli`).
"""

from agents.training.cli import run

if __name__ == "__main__":
    run()
