"""Agents for lipgym: the plan-only baseline, SB3 configs (rl-zoo3 YAML), checkpoint tools."""

from agents.plan_only import PlanOnlyAgent

__all__ = ["PlanOnlyAgent"]
