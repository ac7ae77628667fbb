"""Env configs as ``config.json`` stores them, and their field-by-field differences."""

from __future__ import annotations

import dataclasses
import json
from typing import Any

from lipgym.envs.config import PerturbationConfig, RewardWeights, WalkEnvConfig

__all__ = ["config_as_json", "config_diff", "dotted"]

_GROUPS = {
    "reward": {f.name for f in dataclasses.fields(RewardWeights)},
    "perturbation": {f.name for f in dataclasses.fields(PerturbationConfig)},
}


def dotted(key: str) -> str:
    """The dotted field name of a flat override (``push`` → ``perturbation.push``)."""
    if "." in key or key in {f.name for f in dataclasses.fields(WalkEnvConfig)}:
        return key
    return next((f"{g}.{key}" for g, names in _GROUPS.items() if key in names), key)


def _flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(d, dict):
        out: dict[str, Any] = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: d}


def config_as_json(cfg: WalkEnvConfig) -> dict[str, Any]:
    """The config as config.json stores it (tuples become lists)."""
    return json.loads(json.dumps(dataclasses.asdict(cfg)))


def config_diff(
    trained: dict[str, Any], evaluated: dict[str, Any], exempt: set[str] = frozenset()
) -> list[dict[str, Any]]:
    """Field-by-field differences ``[{"field", "trained", "evaluated"}]`` of two configs (as
    dicts), skipping fields named in ``exempt`` (dotted; a group name exempts its fields)."""
    a, b = _flatten(trained), _flatten(evaluated)
    out = []
    for k in sorted(set(a) | set(b)):
        if any(k == e or k.startswith(e + ".") for e in exempt):
            continue
        va, vb = a.get(k, "<missing>"), b.get(k, "<missing>")
        if va != vb:
            out.append({"field": k, "trained": va, "evaluated": vb})
    return out
