"""The analytical controller as an agent: it always returns the zero residual.

In ``lipgym/G1Walk-v0`` (``prior="plan"``) a zero action *is* the plan-only controller, so this
agent lets every tool (evaluation, benchmarks, videos) treat the baseline like a checkpoint.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

__all__ = ["PlanOnlyAgent"]


class PlanOnlyAgent:
    """Zero residual with SB3's ``predict`` signature.

    Args:
        action_space: the env's action space (a ``Box``); its shape sets the output's.
    """

    name = "plan-only"

    def __init__(self, action_space: spaces.Box) -> None:
        if not isinstance(action_space, spaces.Box):
            raise ValueError(f"action_space must be a gymnasium Box, got {type(action_space)}")
        self.action_space = action_space

    def predict(
        self,
        observation: NDArray[Any],
        state: Any = None,
        episode_start: NDArray[np.bool_] | None = None,
        deterministic: bool = True,
    ) -> tuple[NDArray[np.float32], Any]:
        """``(zeros, state)``: one zero action per observation (batched or not)."""
        obs = np.asarray(observation)
        shape = self.action_space.shape
        batched = obs.ndim > 1
        out = np.zeros(((obs.shape[0],) if batched else ()) + shape, dtype=np.float32)
        return out, state
