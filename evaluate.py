"""Evaluate residual-policy checkpoints against the plan-only controller on fixed scenarios.

    python evaluate.py [RUN_DIR_OR_CHECKPOINT ...] [--suite all|envelope|flat|speed|push|...]
        [--episodes N] [--seed S] [--workers W] [--json out.json] [--csv out.csv] [--plot DIR]

A thin command line over :mod:`agents.evaluation` (``python evaluate.py --help``; the options
and the protocol: :mod:`agents.evaluation.cli`).
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen video; before mujoco is imported

from agents.evaluation.cli import run

if __name__ == "__main__":
    run()
