"""The agents an evaluation runs: the plan-only baseline or an SB3 checkpoint."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from agents.plan_only import PlanOnlyAgent
from lipgym.control import DEFAULT_PRESET

__all__ = ["PLAN_ONLY", "AgentSpec", "unique_names"]


@dataclass(frozen=True)
class AgentSpec:
    """An agent to evaluate: the plan-only baseline (``path`` None) or an SB3 checkpoint.

    Attributes:
        name: the agent's name in reports (a baseline's names its controller preset).
        path: the model zip (None: plan-only, the zero residual).
        algo: the SB3 algorithm (``"ppo"``, ``"sac"``).
        vecnormalize: the VecNormalize pickle beside the model (None: none).
        env: the env id it was trained on.
        env_config: its training env config (JSON layout); a baseline's holds the controller
            options it runs with.
        num_timesteps: env steps trained.
        preset: the controller preset it acts on (:mod:`lipgym.control.presets`; None where
            its controller matches none).
        pickle_allowed: it has no safe files and its pickles were allowed (its run was
            written on this machine, or ``--trust-pickle``).
    """

    name: str
    path: str | None = None
    algo: str | None = None
    vecnormalize: str | None = None
    env: str | None = None
    env_config: dict[str, Any] | None = None
    num_timesteps: int | None = None
    preset: str | None = None
    pickle_allowed: bool = False

    def describe(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if k != "env_config"}


#: the registered controller (:data:`lipgym.control.DEFAULT_PRESET`) with the zero residual:
#: the benchmark's baseline
PLAN_ONLY = AgentSpec(PlanOnlyAgent.name, preset=DEFAULT_PRESET)


def unique_names(agents: list[AgentSpec]) -> list[AgentSpec]:
    """``agents`` with a repeated name suffixed ``#<index>`` (two runs may share a model stem)."""
    names = [a.name for a in agents]
    return [
        dataclasses.replace(a, name=f"{a.name}#{i}") if names.count(a.name) > 1 else a
        for i, a in enumerate(agents)
    ]
