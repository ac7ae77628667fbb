"""Read algorithm settings from the rl-zoo3-format YAML files in ``agents/``.

rl-zoo3 trains from the same files (``python -m rl_zoo3.train --conf-file agents/ppo.yml``).
Its own reader is not reused: it is an optional extra here, and it evaluates ``policy_kwargs``
with a bare ``eval`` where :func:`load_hyperparams` allows ``dict(...)`` and ``nn.*`` only.
"""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import torch.nn as nn
import yaml

__all__ = ["AGENTS_DIR", "load_hyperparams"]

#: where the algorithm YAML files (``ppo.yml``, ``ppo_kl.yml``, ``sac.yml``) live
AGENTS_DIR = Path(__file__).resolve().parents[1]

# keys rl-zoo3 consumes itself rather than passing to the algorithm
_ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_wrapper", "frame_stack")


def _eval_policy_kwargs(text: str) -> dict[str, Any]:
    """Evaluate rl-zoo3's ``policy_kwargs`` string with ``dict`` and ``nn`` only."""
    tree = ast.parse(text, mode="eval")
    for node in ast.walk(tree):
        if isinstance(node, ast.Name) and node.id not in ("dict", "nn"):
            raise ValueError(f"policy_kwargs may only use dict(...) and nn.*, found {node.id!r}")
    return eval(
        compile(tree, "<policy_kwargs>", "eval"), {"__builtins__": {}}, {"dict": dict, "nn": nn}
    )


def load_hyperparams(algo: str, env_id: str, path: str | Path | None = None) -> dict[str, Any]:
    """``{"algo_kwargs", "normalize", "n_envs", "n_timesteps", "policy"}`` for ``env_id``."""
    path = AGENTS_DIR / f"{algo}.yml" if path is None else Path(path)
    if not path.exists():
        raise ValueError(f"no hyperparameter file for algo {algo!r}: {path} does not exist")
    with open(path) as fh:
        table = yaml.safe_load(fh)
    if env_id not in table:
        raise ValueError(f"{path} has no entry for env {env_id!r} (has: {sorted(table)})")
    entry = dict(table[env_id])
    normalize = entry.get("normalize", False)
    if isinstance(normalize, str):
        normalize = ast.literal_eval(normalize)
    if normalize is True:
        normalize = {"norm_obs": True, "norm_reward": True}
    kwargs = {k: v for k, v in entry.items() if k not in _ZOO_KEYS}
    if isinstance(kwargs.get("policy_kwargs"), str):
        kwargs["policy_kwargs"] = _eval_policy_kwargs(kwargs["policy_kwargs"])
    return {
        "source": {"file": str(path), "entry": table[env_id]},
        "algo_kwargs": kwargs,
        "normalize": normalize or None,
        "n_envs": int(entry.get("n_envs", 1)),
        "n_timesteps": int(float(entry.get("n_timesteps", 1e6))),
        "policy": entry.get("policy", "MlpPolicy"),
    }
