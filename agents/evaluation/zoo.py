"""rl-zoo3 runs as checkpoints: what ``python -m rl_zoo3.train`` saves, evaluated like a
``train.py`` run.

rl-zoo3's layout (``-f LOG``): ``LOG/<algo>/<env-name>_<n>/`` holds the final model
``<env-name>.zip`` (``<env-name>`` is the env id with ``/`` as ``-``), ``best_model.zip`` when it
evaluated during training, and ``<env-name>/`` with ``args.yml`` (the command's options: algo,
env id, ``env_kwargs``), ``config.yml`` (the hyperparameters, ``normalize`` among them) and
``vecnormalize.pkl``. :func:`zoo_run` reads those with YAML's safe loader (its files tag their
mappings as ``OrderedDict``; that tag, and only it, is read as a mapping) and gives the run's
config in the layout of ``train.py``'s ``config.json``. An rl-zoo3 model and its VecNormalize are
pickle-based: evaluating them needs ``--trust-pickle``, or one ``python -m agents.tools.convert``
of the run.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from lipgym.errors import CheckpointError

__all__ = ["ZooRun", "zoo_run"]


class _ZooLoader(yaml.SafeLoader):
    """The safe loader, plus rl-zoo3's ``OrderedDict`` tag read as a plain mapping."""


def _ordered_dict(loader: yaml.SafeLoader, node: yaml.Node) -> dict[str, Any]:
    (pairs,) = loader.construct_sequence(node, deep=True)
    return {k: v for k, v in pairs}


_ZooLoader.add_constructor(
    "tag:yaml.org,2002:python/object/apply:collections.OrderedDict", _ordered_dict
)


@dataclass(frozen=True)
class ZooRun:
    """An rl-zoo3 run: its model zip and the config ``train.py`` would have written for it."""

    model: Path
    config: dict[str, Any]
    vecnormalize: Path | None


def _read(path: Path) -> dict[str, Any]:
    try:
        data = yaml.load(path.read_text(), Loader=_ZooLoader)
    except (OSError, yaml.YAMLError) as exc:
        raise CheckpointError(f"cannot read {path}: {exc}") from exc
    if not isinstance(data, dict):
        raise CheckpointError(f"{path} is not an rl-zoo3 options file (a mapping)")
    return data


def _layout(path: Path) -> tuple[Path, Path] | None:
    """``(model zip, the run's <env-name>/ folder)`` of an rl-zoo3 run folder or model zip."""
    if path.is_dir():
        for sub in sorted(p for p in path.iterdir() if (p / "args.yml").is_file()):
            for name in (f"{sub.name}.zip", "best_model.zip"):
                if (path / name).is_file():
                    return path / name, sub
        return None
    if path.suffix == ".zip":
        for sub in sorted(p for p in path.parent.iterdir() if (p / "args.yml").is_file()):
            return path, sub
    return None


def zoo_run(path: str | Path) -> ZooRun | None:
    """The rl-zoo3 run at ``path`` (its folder or a model zip in it); None if ``path`` does not
    have rl-zoo3's layout. :class:`CheckpointError` naming the file where its options cannot be
    read."""
    found = _layout(Path(path))
    if found is None:
        return None
    model, meta = found
    args, hyper = (
        _read(meta / "args.yml"),
        _read(meta / "config.yml") if (meta / "config.yml").exists() else {},
    )
    for key in ("algo", "env"):
        if key not in args:
            raise CheckpointError(f"{meta / 'args.yml'} has no {key!r}")
    normalize = hyper.get("normalize", False)
    if isinstance(normalize, str):
        normalize = ast.literal_eval(normalize)  # a literal, as rl-zoo3 writes it
    if normalize is True:
        normalize = {"norm_obs": True, "norm_reward": True}
    npath = meta / "vecnormalize.pkl"
    config = {
        "env": args["env"],
        "algo": args["algo"],
        "seed": args.get("seed"),
        "env_kwargs": dict(args.get("env_kwargs") or {}),
        "hyperparams": {"normalize": normalize or None, "source": {"file": str(meta)}},
        "trained_with": "rl-zoo3",
    }
    return ZooRun(model=model, config=config, vecnormalize=npath if npath.exists() else None)
