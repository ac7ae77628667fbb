"""A study's YAML file: the training runs it stands for and each one's ``train.py`` options.

    name: example                  # the study's folder name (studies/<name>)
    env: lipgym/G1WalkPush-v0      # train.py --env
    algo: ppo                      # train.py --algo
    seeds: [0, 1]                  # every seed ...
    grid:                          # ... times every combination of these (the algorithm's
      learning_rate: [1.0e-4, 3.0e-4]   # hyperparameters: keys of agents/<algo>.yml)
    hyperparams: {n_steps: 128}    # the same for every trial
    train:                         # train.py options for every trial (long names, no dashes;
      total_timesteps: 256         # true: a flag; env_kwargs: a mapping)
    cpus_per_trial: 1              # CPUs a trial asks of Ray (default: train's n_envs)
    max_failures: 1                # Tune runs a failed trial again (resuming it) this often

A trial is one ``(seed, grid point)``; its run directory is ``<study>/runs/<trial name>`` and its
hyperparameters ``agents/<algo>.yml``'s entry for ``env`` (or ``conf_file``'s) with
``hyperparams`` and the grid point on top, written beside the run as ``hyperparams.yml``.
"""

from __future__ import annotations

import inspect
import itertools
import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from lipgym.errors import ConfigError

__all__ = ["StudySpec", "load_study", "trial_argv", "trial_name", "write_hyperparams"]

#: train.py options the study sets itself for each trial
_OWN = ("env", "algo", "seed", "run_dir", "resume", "conf_file", "init_from")
_KEYS = {
    "name", "env", "algo", "seeds", "grid", "hyperparams", "train", "cpus_per_trial",
    "max_failures", "conf_file",
}  # fmt: skip


@dataclass(frozen=True)
class StudySpec:
    """A parsed study file (see the module docstring for each field)."""

    name: str
    env: str
    algo: str
    seeds: tuple[int, ...]
    grid: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    hyperparams: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    cpus_per_trial: float = 1.0
    max_failures: int = 1
    conf_file: str | None = None

    def trials(self) -> list[dict[str, Any]]:
        """Every trial's ``{"seed", **grid point}``, seeds outermost."""
        keys = sorted(self.grid)
        return [
            {"seed": s, **dict(zip(keys, values, strict=True))}
            for s in self.seeds
            for values in itertools.product(*(self.grid[k] for k in keys))
        ]


def trial_name(trial: dict[str, Any]) -> str:
    """A trial's run directory name: ``seed=0,learning_rate=0.0003`` as ``seed0_learning_rate3e-04``
    (characters other than letters, digits, ``.``, ``+``, ``-`` dropped)."""

    def text(v: Any) -> str:
        return f"{v:g}" if isinstance(v, float) else str(v)

    parts = [f"{k}{text(trial[k])}" for k in ["seed", *sorted(k for k in trial if k != "seed")]]
    return re.sub(r"[^A-Za-z0-9._+-]+", "", "_".join(p.replace("_", "-") for p in parts))


def _option(key: str, value: Any) -> list[str]:
    """``train: {key: value}`` as train.py arguments."""
    flag = "--" + key.replace("_", "-")
    if value is True:
        return [flag]
    if value is False or value is None:
        return []
    if key == "env_kwargs":
        return [flag, json.dumps(value)]
    return [flag, str(value)]


def trial_argv(spec: StudySpec, trial: dict[str, Any], run_dir: Path) -> list[str]:
    """``train.py`` arguments of one trial into ``run_dir`` (its ``hyperparams.yml`` there)."""
    argv = ["--env", spec.env, "--algo", spec.algo, "--seed", str(trial["seed"])]
    argv += ["--run-dir", str(run_dir), "--conf-file", str(run_dir / "hyperparams.yml")]
    for key, value in spec.train.items():
        argv += _option(key, value)
    return argv


def _base_entry(spec: StudySpec) -> dict[str, Any]:
    from agents.training.hyperparams import AGENTS_DIR

    path = Path(spec.conf_file) if spec.conf_file else AGENTS_DIR / f"{spec.algo}.yml"
    if not path.is_file():
        raise ConfigError(f"study conf_file: {path} does not exist")
    table = yaml.safe_load(path.read_text()) or {}
    if spec.env not in table:
        raise ConfigError(f"study env: {path} has no entry for {spec.env!r} (has {sorted(table)})")
    return dict(table[spec.env])


def write_hyperparams(spec: StudySpec, trial: dict[str, Any], run_dir: Path) -> Path:
    """Write the trial's hyperparameter file (rl-zoo3 format, one entry) into ``run_dir``."""
    entry = {**_base_entry(spec), **spec.hyperparams}
    entry.update({k: v for k, v in trial.items() if k != "seed"})
    run_dir.mkdir(parents=True, exist_ok=True)
    path = run_dir / "hyperparams.yml"
    path.write_text(yaml.safe_dump({spec.env: entry}, sort_keys=False))
    return path


def _check_hyperparams(spec: StudySpec) -> None:
    """Every hyperparameter name is one the algorithm (or rl-zoo3's reader) takes."""
    from agents.training.checkpoints import ALGOS
    from agents.training.hyperparams import _ZOO_KEYS

    known = set(inspect.signature(ALGOS[spec.algo].__init__).parameters) | set(_ZOO_KEYS)
    known -= {"self", "env", "n_timesteps"}
    for where in ("grid", "hyperparams"):
        bad = sorted(set(getattr(spec, where)) - known)
        if bad:
            raise ConfigError(f"study {where}: unknown {spec.algo} hyperparameter(s) {bad}")


def _check_train(spec: StudySpec) -> None:
    """The ``train`` options parse as train.py's (no option the study sets itself)."""
    from agents.training.cli import build_parser

    own = sorted(set(spec.train) & set(_OWN))
    if own:
        raise ConfigError(f"study train: {own} are set by the study itself (its env/algo/seeds)")
    parser = build_parser()
    dests = {a.dest for a in parser._actions}
    bad = sorted(set(spec.train) - dests)
    if bad:
        raise ConfigError(f"study train: unknown train.py option(s) {bad}")
    argv = [a for k, v in spec.train.items() for a in _option(k, v)]
    try:
        parser.exit_on_error = False
        parser.parse_args(argv)
    except (SystemExit, Exception) as exc:
        raise ConfigError(f"study train: {argv} are not valid train.py options: {exc}") from None


def load_study(path: str | Path) -> StudySpec:
    """Parse and check the study file ``path``; :class:`ConfigError` naming the bad field."""
    path = Path(path)
    try:
        raw = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise ConfigError(f"cannot read study file {path}: {exc}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"study file {path}: expected a mapping of fields, got {raw!r}")
    unknown = sorted(set(raw) - _KEYS)
    if unknown:
        raise ConfigError(f"study file {path}: unknown field(s) {unknown}; known {sorted(_KEYS)}")
    for req in ("name", "env", "algo", "seeds"):
        if req not in raw:
            raise ConfigError(f"study file {path}: field {req!r} is missing")
    seeds = raw["seeds"]
    if not isinstance(seeds, list) or not seeds or not all(type(s) is int for s in seeds):
        raise ConfigError(f"study seeds: a non-empty list of integers, got {seeds!r}")
    grid = raw.get("grid") or {}
    if not isinstance(grid, dict) or not all(isinstance(v, list) and v for v in grid.values()):
        raise ConfigError(f"study grid: a mapping of name to a non-empty list, got {grid!r}")
    for name in ("hyperparams", "train"):
        if not isinstance(raw.get(name) or {}, dict):
            raise ConfigError(f"study {name}: a mapping, got {raw[name]!r}")
    train = dict(raw.get("train") or {})
    cpus = raw.get("cpus_per_trial", train.get("n_envs", 1))
    if isinstance(cpus, bool) or not isinstance(cpus, int | float) or not cpus > 0:
        raise ConfigError(f"study cpus_per_trial: a number > 0, got {cpus!r}")
    failures = raw.get("max_failures", 1)
    if isinstance(failures, bool) or not isinstance(failures, int) or failures < 0:
        raise ConfigError(f"study max_failures: an integer >= 0, got {failures!r}")
    if not re.fullmatch(r"[A-Za-z0-9._-]+", str(raw["name"])):
        raise ConfigError(f"study name: letters, digits, '.', '_', '-' only, got {raw['name']!r}")
    from agents.training.checkpoints import ALGOS

    if raw["algo"] not in ALGOS:
        raise ConfigError(f"study algo: one of {sorted(ALGOS)}, got {raw['algo']!r}")
    spec = StudySpec(
        name=str(raw["name"]),
        env=str(raw["env"]),
        algo=str(raw["algo"]),
        seeds=tuple(seeds),
        grid={k: tuple(v) for k, v in grid.items()},
        hyperparams=dict(raw.get("hyperparams") or {}),
        train=train,
        cpus_per_trial=float(cpus),
        max_failures=failures,
        conf_file=raw.get("conf_file"),
    )
    import gymnasium as gym

    import lipgym  # noqa: F401  (registers the env ids)

    try:
        gym.spec(spec.env)
    except gym.error.Error as exc:
        raise ConfigError(f"study env: {exc}") from None
    _check_hyperparams(spec)
    _check_train(spec)
    _base_entry(spec)
    return spec
