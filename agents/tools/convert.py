"""Convert a run's pickle-based checkpoints to the safe format (no pickle in it).

    python -m agents.tools.convert RUN_DIR_OR_MODEL_ZIP [...] [--trust-pickle] [--drop-pickles]

Each SB3 model zip of a run (``final_model.zip``, ``best/best_model.zip``,
``checkpoints/step_<n>.zip``, an rl-zoo3 run's final model, or the zip given) gets its
``<stem>.safetensors`` and ``<stem>.json`` beside it (:mod:`agents.training.safe_checkpoint`);
evaluation then loads those and never the pickles. Reading the zips and VecNormalize pickles to
convert them unpickles them, so a run that this machine did not write needs ``--trust-pickle``
(exit 2 without it).
``--drop-pickles`` removes the zips and pickles once their safe files are written and checked
(a shipped checkpoint; ``--resume`` needs the zips).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli import add_trust_pickle, run_command
from agents.evaluation.zoo import zoo_run
from agents.training.checkpoints import (
    is_train_run,
    load_model,
    read_run_config,
    read_vecnormalize,
    run_dir_of,
    vecnormalize_path,
)
from agents.training.safe_checkpoint import load_safe, require_trusted, write_safe
from lipgym.errors import CheckpointError

__all__ = ["convert", "main"]


def _zips(path: Path) -> list[Path]:
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise CheckpointError(f"{path} does not exist")
    found = [path / "final_model.zip", path / "best" / "best_model.zip"]
    found += sorted((path / "checkpoints").glob("step_*.zip"))
    zips = [z for z in found if z.exists()]
    if not zips:
        raise CheckpointError(f"no SB3 model zip in {path} (final_model.zip, best/, checkpoints/)")
    return zips


def convert(path: str | Path, trust_pickle: bool = False, drop_pickles: bool = False) -> list[Path]:
    """Write the safe files of every model zip of ``path``; the safe tensor files written.

    Raises:
        CheckpointError: the run was not written on this machine and ``trust_pickle`` is off
            (before any pickle is read), or a file cannot be read.
    """
    zoo = None if is_train_run(path) else zoo_run(path)
    if zoo is not None:  # an rl-zoo3 run: its final (or best) model
        zips, config = [zoo.model], zoo.config
    else:
        zips = _zips(Path(path))
        config = read_run_config(run_dir_of(zips[0]))
    for z in zips:
        require_trusted(z, config, trust_pickle)
    written = []
    for z in zips:
        model = load_model(z, config.get("algo"), device="cpu")
        npath = vecnormalize_path(z)
        if npath.exists():  # write_safe reads the statistics from the model's VecNormalize
            model._vec_normalize_env = read_vecnormalize(npath)
        tensors, _ = write_safe(model, z)
        safe = load_safe(z)  # read back: the description and the weights agree
        if safe.num_timesteps != model.num_timesteps:
            raise CheckpointError(f"{tensors}: read back {safe.num_timesteps} steps")
        written.append(tensors)
        if drop_pickles:
            z.unlink()
            if npath.exists():
                npath.unlink()
    return written


def main(argv: list[str] | None = None) -> list[Path]:
    p = argparse.ArgumentParser(description="Convert checkpoints to the pickle-free format.")
    p.add_argument("paths", nargs="+", help="run directories or model zips")
    add_trust_pickle(p)
    p.add_argument("--drop-pickles", action="store_true", help="remove the zips and pickles")
    args = p.parse_args(argv)
    out = []
    for path in args.paths:
        for tensors in convert(path, args.trust_pickle, args.drop_pickles):
            print(f"wrote {tensors} and {tensors.with_suffix('.json').name}")
            out.append(tensors)
    return out


if __name__ == "__main__":
    run_command(main)
