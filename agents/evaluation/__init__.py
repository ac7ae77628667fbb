"""The evaluation library: residual-policy checkpoints against the plan-only baseline.

- :mod:`~agents.evaluation.scenarios`: scenarios and suites (env overrides, push sweeps, seeds);
- :mod:`~agents.evaluation.specs`, :mod:`~agents.evaluation.priors`,
  :mod:`~agents.evaluation.loading`: the agents (plan-only, checkpoints), the interface and
  controller each acts through, loading and checking them;
- :mod:`~agents.evaluation.episode`: the episode loop;
- :mod:`~agents.evaluation.metrics`: per (agent, scenario) metrics;
- :mod:`~agents.evaluation.runner`: the whole run in worker processes;
- :mod:`~agents.evaluation.ray_executor`: the episodes as Ray tasks (``evaluate.py --ray``;
  imported only then);
- :mod:`~agents.evaluation.report`, :mod:`~agents.evaluation.compare`: tables, CSV, plots and
  the comparison with plan-only;
- :mod:`~agents.evaluation.cli`: ``evaluate.py``.

Every episode is fully determined by (scenario, level, episode index, base seed): its seed is
``episode_seed(seed, i)`` (the same for every agent, scenario and level: paired comparisons) and
a fresh env is built for it, so results do not depend on which worker ran it or in which order.
"""

from __future__ import annotations

import importlib
from typing import Any

#: public name → the submodule it lives in (imported on first use: ``python -m
#: agents.evaluation.<module>`` then runs a module that is not imported already)
_EXPORTS = {
    "AgentSpec": "specs",
    "EVAL_ENV": "scenarios",
    "INTERFACE_FIELDS": "priors",
    "METRICS": "scenarios",
    "PLAN_ONLY": "specs",
    "PRIOR_FIELDS": "priors",
    "STEP_ADJUST": "priors",
    "SUITES": "scenarios",
    "Scenario": "scenarios",
    "agent_config": "runner",
    "agent_interface": "priors",
    "agent_policy": "loading",
    "aggregate": "metrics",
    "baseline_agents": "priors",
    "baseline_name": "priors",
    "build_suite": "scenarios",
    "checkpoint_interface": "loading",
    "clear_cache": "loading",
    "config_as_json": "configs",
    "config_diff": "configs",
    "dotted": "configs",
    "episode_overrides": "runner",
    "episode_seed": "scenarios",
    "evaluate": "runner",
    "impulse_at_50": "metrics",
    "impulse_at_50_bounds": "metrics",
    "init_worker": "loading",
    "interface_of": "priors",
    "load_agent_spec": "loading",
    "load_checkpoints": "loading",
    "make_env": "env_factory",
    "mismatches": "runner",
    "print_report": "report",
    "run_episode": "episode",
    "shipped_checkpoints": "loading",
    "training_env_config": "loading",
    "unique_names": "specs",
    "uses_step_adjust": "priors",
    "write_csv": "report",
    "write_plots": "report",
    "write_videos": "runner",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name in _EXPORTS:
        value = getattr(importlib.import_module(f"agents.evaluation.{_EXPORTS[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'agents.evaluation' has no attribute {name!r}")
