"""Agents for lipgym: the plan-only baseline, training helpers (:mod:`agents.training`), the
evaluation library (:mod:`agents.evaluation`) and research tools (:mod:`agents.tools`); the
algorithm settings are the rl-zoo3-format YAML files beside this module (``ppo.yml``, ...).

Importing it registers the lipgym env ids (``import lipgym``), which every part of it makes.
"""

import lipgym  # noqa: F401  (registers the env ids)
from agents.plan_only import PlanOnlyAgent

__all__ = ["PlanOnlyAgent"]
