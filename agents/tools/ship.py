"""Copy one checkpoint of a train.py run into a small, self-contained run directory to ship.

    python -m agents.tools.ship RUN_DIR OUT_DIR [--step final|best|N] [--max-mb 5]

``OUT_DIR`` gets what evaluation and the learning curves read, and nothing else: the chosen
model (the run's final model, its best one, or ``checkpoints/step_<N>.zip``) in the safe format
only, ``final_model.safetensors`` and ``final_model.json`` (no pickle is shipped:
:mod:`agents.training.safe_checkpoint`), ``config.json`` (the run's, plus ``shipped_from``: the
source file and its env steps), ``eval/`` (the fixed-seed evaluation logs, and the training
return from TensorBoard as ``eval/train_return.json``: no event files are shipped). The copy is
refused (``ValueError``, nothing written) if the safe files exceed ``--max-mb``.
"""

from __future__ import annotations

import argparse
import datetime
import json
import shutil
import tempfile
from pathlib import Path

from agents.cli import add_trust_pickle
from agents.tools.convert import convert
from agents.training.checkpoints import atomic_write_json, vecnormalize_path
from agents.training.safe_checkpoint import has_safe, load_safe, require_trusted, safe_paths
from lipgym.errors import CheckpointError

__all__ = ["ship", "write_train_return"]


def _model_path(run_dir: Path, step: str) -> Path:
    if step == "final":
        path = run_dir / "final_model.zip"
    elif step == "best":
        path = run_dir / "best" / "best_model.zip"
    elif step.isdigit():
        path = run_dir / "checkpoints" / f"step_{int(step)}.zip"
    else:
        raise ValueError(f"--step must be 'final', 'best' or a step count, got {step!r}")
    if not path.exists():
        raise CheckpointError(f"{path} does not exist")
    return path


def write_train_return(run_dir: str | Path, out_dir: str | Path) -> Path | None:
    """``out_dir/eval/train_return.json``: the training return (``rollout/ep_rew_mean``) of
    ``run_dir``'s TensorBoard logs, what the learning curves draw; None without any logs."""
    from agents.tools.curves import TRAIN_RETURN_FILE, tensorboard_scalar

    steps, values = tensorboard_scalar(Path(run_dir) / "tb", "rollout/ep_rew_mean")
    if not steps:
        return None
    out = Path(out_dir) / TRAIN_RETURN_FILE
    atomic_write_json(out, {"steps": steps, "ep_rew_mean": values})
    return out


def ship(
    run_dir: str | Path,
    out_dir: str | Path,
    step: str = "final",
    max_mb: float = 5.0,
    trust_pickle: bool = False,
) -> Path:
    """Copy ``run_dir``'s checkpoint ``step`` into ``out_dir`` (replaced as a whole, atomically
    renamed into place); returns ``out_dir``. A model without its safe files gets them written
    from its zip, which a run this machine did not write allows only with ``trust_pickle``."""
    run_dir, out_dir = Path(run_dir), Path(out_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    model = _model_path(run_dir, step)
    out_dir.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out_dir.name}-", dir=out_dir.parent))
    try:
        if has_safe(model):
            for src, dst in zip(safe_paths(model), safe_paths(tmp / "final_model"), strict=True):
                shutil.copy2(src, dst)
        else:  # an older run: its safe files from the zip (trusted: it is unpickled)
            require_trusted(model, cfg, trust_pickle)
            shutil.copy2(model, tmp / "final_model.zip")
            norm = vecnormalize_path(model)
            if norm.exists():
                shutil.copy2(norm, vecnormalize_path(tmp / "final_model.zip"))
            convert(tmp / "final_model.zip", trust_pickle=True, drop_pickles=True)
        size_mb = sum(p.stat().st_size for p in safe_paths(tmp / "final_model")) / 2**20
        if size_mb > max_mb:
            raise ValueError(
                f"{model}: {size_mb:.1f} MB in the safe format, over --max-mb {max_mb}"
            )
        steps = load_safe(tmp / "final_model").num_timesteps
        if (run_dir / "eval").is_dir():
            shutil.copytree(run_dir / "eval", tmp / "eval")
        write_train_return(run_dir, tmp)
        saved = datetime.datetime.fromtimestamp(model.stat().st_mtime)
        shipped = {
            "path": str(model),
            "num_timesteps": steps,
            "saved": saved.isoformat("T", "seconds"),
        }
        if "started" in cfg:  # the wall time up to this checkpoint (a run stopped hard has none)
            started = datetime.datetime.fromisoformat(cfg["started"])
            shipped["wall_time_s"] = round((saved - started).total_seconds(), 1)
        cfg["shipped_from"] = shipped
        atomic_write_json(tmp / "config.json", cfg)
        if out_dir.exists():
            shutil.rmtree(out_dir)
        tmp.rename(out_dir)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return out_dir


def main(argv: list[str] | None = None) -> Path:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("run_dir")
    p.add_argument("out_dir")
    p.add_argument("--step", default="final", help="final (default), best, or a step count")
    p.add_argument("--max-mb", type=float, default=5.0, help="size limit of the safe files")
    add_trust_pickle(p)
    args = p.parse_args(argv)
    out = ship(args.run_dir, args.out_dir, args.step, args.max_mb, args.trust_pickle)
    total = sum(f.stat().st_size for f in out.rglob("*") if f.is_file()) / 2**20
    print(f"shipped {args.run_dir} ({args.step}) to {out}: {total:.1f} MB")
    return out


if __name__ == "__main__":
    main()
