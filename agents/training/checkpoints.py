"""Atomic checkpoint writes and checked loading of SB3 models with their VecNormalize.

A checkpoint is ``<name>.zip`` (the SB3 model, optimizer state included) and
``<name>_vecnormalize.pkl`` beside it; the run directory's ``config.json`` holds the env id and
config they were trained with, and how the run ended (``status``: ``"running"``, ``"finished"``,
``"interrupted"`` or ``"crashed"``, with the exception). Every file is written to a temporary
name and renamed, so a kill never leaves a half-written checkpoint. A crashed run's model is
``crashed_model.zip``: kept for a look, never taken as the run's final model.
"""

from __future__ import annotations

import json
import os
import pickle
import tempfile
import zipfile
from pathlib import Path
from typing import Any

from stable_baselines3 import PPO, SAC
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.vec_env import VecNormalize

from agents.training.safe_checkpoint import write_safe
from lipgym.errors import CheckpointError

__all__ = [
    "ALGOS",
    "CheckpointError",
    "atomic_write_json",
    "find_checkpoint",
    "is_train_run",
    "last_checkpoints",
    "load_model",
    "load_vecnormalize",
    "read_run_config",
    "read_vecnormalize",
    "run_crashed",
    "save_checkpoint",
]

ALGOS: dict[str, type[BaseAlgorithm]] = {"ppo": PPO, "sac": SAC}


def _atomic(path: Path, write) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    os.chmod(tmp, 0o644)  # mkstemp makes 0600; checkpoints are ordinary files
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def atomic_write_json(path: str | Path, obj: Any) -> None:
    """Write ``obj`` as JSON to ``path`` atomically."""

    def write(tmp: str) -> None:
        with open(tmp, "w") as fh:
            json.dump(obj, fh, indent=2, default=str)

    _atomic(Path(path), write)


def save_checkpoint(model: BaseAlgorithm, path: str | Path) -> tuple[Path, Path | None]:
    """Save ``model`` to ``path`` (.zip), its VecNormalize beside it and the pickle-free safe
    files (:mod:`agents.training.safe_checkpoint`), each atomically. The zip is written last,
    so a run killed while saving never leaves a zip without its companions (a resume takes
    the newest zip)."""
    path = Path(path)
    if path.suffix != ".zip":
        path = path.with_suffix(".zip")

    def write_model(tmp: str) -> None:
        model.save(tmp)  # SB3 appends .zip to names without it
        if os.path.exists(tmp + ".zip"):
            os.replace(tmp + ".zip", tmp)

    venv = model.get_vec_normalize_env()
    norm_path = None
    if venv is not None:
        norm_path = path.with_name(path.stem + "_vecnormalize.pkl")
        _atomic(norm_path, venv.save)
    write_safe(model, path)  # the pickle-free copy evaluation loads (safe_checkpoint)
    _atomic(path, write_model)
    return path, norm_path


def _steps_of(zip_path: Path) -> int:
    """Env steps a model zip was saved at: from ``step_<n>``, else the run's config.json."""
    stem = zip_path.stem
    if stem.startswith("step_") and stem[5:].isdigit():
        return int(stem[5:])
    try:
        cfg = json.loads((run_dir_of(zip_path) / "config.json").read_text())
        return int(cfg.get("num_timesteps", -1))
    except (CheckpointError, ValueError, OSError):
        return -1


def find_checkpoint(path: str | Path, latest: bool = False) -> Path:
    """The model zip of a run directory, or a zip path as given.

    Default (evaluation): the final model, else the best one, else the latest checkpoint; a
    directory that holds only the safe files of its model (a shipped checkpoint) gives
    ``final_model.safetensors``.
    ``latest=True`` (resuming): the one saved at the most env steps among the final model and
    ``checkpoints/step_<n>.zip`` (a run killed hard leaves a newer step than its final model).
    A crashed run's ``final_model.zip`` (one left by an earlier, finished part of a resumed run)
    is not its final model: evaluation takes its best or latest checkpoint instead.
    """
    p = Path(path)
    if p.is_file():
        return p
    if not p.exists():
        raise CheckpointError(f"checkpoint {p} does not exist")
    ckpts = sorted((p / "checkpoints").glob("step_*.zip"), key=_steps_of)
    crashed = run_crashed(p)
    final = p / "final_model.zip"
    finals = [final] if final.exists() and not crashed else []
    if latest:
        cands = finals + ckpts
        if cands:  # max() keeps the first of equals: the final model wins a tie
            return max(cands, key=_steps_of)
    for cand in (*finals, p / "best" / "best_model.zip"):
        if cand.exists():
            return cand
    if not crashed:  # a shipped checkpoint: the safe files only
        for stem in (p / "final_model", p / "best" / "best_model"):
            if stem.with_suffix(".safetensors").exists():
                return stem.with_suffix(".safetensors")
    if ckpts:
        return ckpts[-1]
    if crashed:
        raise CheckpointError(
            f"run {p} crashed ({_crash_text(p)}) and left no best or periodic checkpoint"
        )
    raise CheckpointError(f"no model found in {p} (final_model.zip, best/, checkpoints/)")


def last_checkpoints(run_dir: str | Path, n: int) -> list[Path]:
    """The last ``n`` periodic checkpoints of a run (``checkpoints/step_<n>.zip``), in order of
    env steps: the candidates a selection rule validates.

    Raises:
        ValueError: ``n < 1``.
        CheckpointError: ``run_dir`` is not a directory or has no periodic checkpoint.
    """
    if n < 1:
        raise ValueError(f"n (checkpoints per run) must be >= 1, got {n}")
    p = Path(run_dir)
    if not p.is_dir():
        raise CheckpointError(f"{p} is not a run directory")
    ckpts = sorted((p / "checkpoints").glob("step_*.zip"), key=_steps_of)
    if not ckpts:
        raise CheckpointError(f"no periodic checkpoint in {p / 'checkpoints'}")
    return ckpts[-n:]


def read_run_config(run_dir: str | Path) -> dict[str, Any]:
    """A run directory's ``config.json``; :class:`CheckpointError` naming it if unreadable."""
    path = Path(run_dir) / "config.json"
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise CheckpointError(f"cannot read {path}: {exc}") from exc


def run_crashed(run_dir: str | Path) -> bool:
    """Whether the run in ``run_dir`` ended with an exception (its ``config.json`` says so)."""
    path = Path(run_dir) / "config.json"
    if not path.exists():
        return False
    return read_run_config(run_dir).get("status") == "crashed"


def _crash_text(run_dir: Path) -> str:
    crash = read_run_config(run_dir).get("crash") or {}
    return crash.get("error", "no error recorded")


def is_train_run(path: str | Path) -> bool:
    """Whether ``path`` is a train.py run directory (its ``config.json`` in it) or a model file
    of one (``config.json`` beside it or in its parent: :func:`run_dir_of`)."""
    path = Path(path)
    if path.is_dir():
        return (path / "config.json").exists()
    return any((p / "config.json").exists() for p in (path.parent, path.parent.parent))


def run_dir_of(model_path: Path) -> Path:
    """The run directory holding ``config.json`` for a model zip."""
    for parent in (model_path.parent, model_path.parent.parent):
        if (parent / "config.json").exists():
            return parent
    raise CheckpointError(f"no config.json beside {model_path} or in its parent directory")


def load_model(path: str | Path, algo: str | None = None, **kwargs: Any) -> BaseAlgorithm:
    """Load an SB3 model zip, naming the file in any error."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"checkpoint {path} does not exist")
    if not zipfile.is_zipfile(path):
        raise CheckpointError(f"checkpoint {path} is not a valid SB3 zip (corrupt or truncated)")
    # A truncated SB3 zip can still pass is_zipfile: the .pth entries are zips themselves, and
    # the end record of one of them may be the last one left in the file.
    try:
        with zipfile.ZipFile(path) as zf:
            names = set(zf.namelist())
    except (zipfile.BadZipFile, OSError) as exc:
        raise CheckpointError(f"checkpoint {path} is not a valid SB3 zip: {exc}") from exc
    if not {"data", "policy.pth"} <= names:
        raise CheckpointError(
            f"checkpoint {path} is not a valid SB3 zip (no 'data'/'policy.pth' entry: corrupt or "
            f"truncated; entries: {sorted(names)})"
        )
    if algo is None:
        algo = read_run_config(run_dir_of(path))["algo"]
    if algo not in ALGOS:
        raise CheckpointError(f"unknown algo {algo!r} for {path}; known: {sorted(ALGOS)}")
    try:
        return ALGOS[algo].load(path, **kwargs)
    except (
        zipfile.BadZipFile,
        KeyError,
        EOFError,
        pickle.UnpicklingError,
        RuntimeError,
        AssertionError,  # SB3: "No data found in the saved file"
    ) as exc:
        raise CheckpointError(f"cannot load checkpoint {path}: {exc}") from exc
    except ValueError as exc:  # SB3: observation/action space mismatch with the given env
        raise CheckpointError(f"checkpoint {path} does not fit this env: {exc}") from exc


def vecnormalize_path(model_path: Path) -> Path:
    """Where the VecNormalize of a model zip lives: ``<stem>_vecnormalize.pkl`` beside it, else
    ``vecnormalize.pkl`` in its folder, else rl-zoo3's ``<env-name>/vecnormalize.pkl`` (the
    folder beside it that holds the run's ``args.yml``)."""
    model_path = Path(model_path)
    beside = model_path.with_name(model_path.stem + "_vecnormalize.pkl")
    if beside.exists():
        return beside
    legacy = model_path.parent / "vecnormalize.pkl"
    if legacy.exists():
        return legacy
    if model_path.parent.is_dir():
        for sub in sorted(model_path.parent.iterdir()):
            if (sub / "args.yml").is_file() and (sub / "vecnormalize.pkl").is_file():
                return sub / "vecnormalize.pkl"
    return beside


def read_vecnormalize(path: str | Path) -> VecNormalize:
    """The VecNormalize pickled at ``path``, without an env (:meth:`VecNormalize.set_venv`
    attaches one); :class:`CheckpointError` naming the file if it cannot be read or holds
    something else."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            vn = pickle.load(fh)
    except Exception as exc:  # a garbage pickle can raise almost anything while it loads
        raise CheckpointError(
            f"cannot read VecNormalize {path}: not a readable pickle ({type(exc).__name__}: {exc})"
        ) from exc
    if not isinstance(vn, VecNormalize):
        raise CheckpointError(
            f"cannot read VecNormalize {path}: it holds a {type(vn).__name__}, not a VecNormalize"
        )
    return vn


def load_vecnormalize(model_path: Path, venv) -> VecNormalize | None:
    """The VecNormalize saved with ``model_path`` wrapped around ``venv``, frozen for evaluation
    (``training=False``, ``norm_reward=False``), or None if the model was trained without one."""
    p = vecnormalize_path(Path(model_path))
    if not p.exists():
        return None
    vn = read_vecnormalize(p)
    try:
        vn.set_venv(venv)
    except (ValueError, AssertionError) as exc:
        raise CheckpointError(f"VecNormalize {p} does not fit this env: {exc}") from exc
    vn.training = False
    vn.norm_reward = False
    return vn
