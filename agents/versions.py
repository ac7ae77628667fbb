"""The versions of the packages a training run or an evaluation report was made with."""

from __future__ import annotations

import platform

__all__ = ["versions"]


def versions() -> dict[str, str]:
    """``{package: version}`` of Python, lipgym and the numerical and RL packages."""
    import gymnasium
    import mujoco
    import numpy
    import stable_baselines3
    import torch

    import lipgym

    return {
        "python": platform.python_version(),
        "lipgym": lipgym.__version__,
        "numpy": numpy.__version__,
        "gymnasium": gymnasium.__version__,
        "mujoco": mujoco.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
    }
