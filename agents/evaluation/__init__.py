"""The evaluation library: residual-policy checkpoints against the plan-only baseline.

- :mod:`~agents.evaluation.scenarios`: scenarios and suites (env overrides, push sweeps, seeds);
- :mod:`~agents.evaluation.specs`, :mod:`~agents.evaluation.priors`,
  :mod:`~agents.evaluation.loading`: the agents (plan-only, checkpoints), the interface and
  controller each acts through, loading and checking them;
- :mod:`~agents.evaluation.episode`: the episode loop;
- :mod:`~agents.evaluation.metrics`: per (agent, scenario) metrics;
- :mod:`~agents.evaluation.runner`: the whole run in worker processes;
- :mod:`~agents.evaluation.report`, :mod:`~agents.evaluation.compare`: tables, CSV, plots and
  the comparison with plan-only;
- :mod:`~agents.evaluation.cli`: ``evaluate.py``.

Every episode is fully determined by (scenario, level, episode index, base seed): its seed is
``episode_seed(seed, i)`` (the same for every agent, scenario and level: paired comparisons) and
a fresh env is built for it, so results do not depend on which worker ran it or in which order.
"""

from agents.evaluation.configs import config_as_json, config_diff, dotted
from agents.evaluation.episode import make_env, run_episode
from agents.evaluation.loading import (
    agent_policy,
    checkpoint_interface,
    clear_cache,
    init_worker,
    load_agent_spec,
    load_checkpoints,
    shipped_checkpoints,
    training_env_config,
)
from agents.evaluation.metrics import aggregate, impulse_at_50, impulse_at_50_bounds
from agents.evaluation.priors import (
    INTERFACE_FIELDS,
    PRIOR_FIELDS,
    STEP_ADJUST,
    agent_interface,
    baseline_agents,
    baseline_name,
    interface_of,
    uses_step_adjust,
)
from agents.evaluation.report import print_report, write_csv, write_plots
from agents.evaluation.runner import episode_overrides, evaluate, mismatches, write_videos
from agents.evaluation.scenarios import (
    EVAL_ENV,
    METRICS,
    SUITES,
    Scenario,
    build_suite,
    episode_seed,
)
from agents.evaluation.specs import PLAN_ONLY, AgentSpec, unique_names

__all__ = [
    "EVAL_ENV",
    "INTERFACE_FIELDS",
    "METRICS",
    "PLAN_ONLY",
    "PRIOR_FIELDS",
    "STEP_ADJUST",
    "SUITES",
    "AgentSpec",
    "Scenario",
    "agent_interface",
    "agent_policy",
    "aggregate",
    "baseline_agents",
    "baseline_name",
    "build_suite",
    "checkpoint_interface",
    "clear_cache",
    "config_as_json",
    "config_diff",
    "dotted",
    "episode_overrides",
    "episode_seed",
    "evaluate",
    "impulse_at_50",
    "impulse_at_50_bounds",
    "init_worker",
    "interface_of",
    "load_agent_spec",
    "load_checkpoints",
    "make_env",
    "mismatches",
    "print_report",
    "run_episode",
    "shipped_checkpoints",
    "training_env_config",
    "unique_names",
    "uses_step_adjust",
    "write_csv",
    "write_plots",
    "write_videos",
]
