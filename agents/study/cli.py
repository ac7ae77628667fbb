"""``python -m agents.study STUDY.yml``: a study's training runs as Ray Tune trials.

    python -m agents.study agents/study/example.yml [--ray ADDRESS] [--cpus N] [--out DIR]
        [--resume] [--max-concurrent N]

Every seed times every grid point of the study file (:mod:`agents.study.config`) is one trial:
``train.py``'s own main with its own run directory (``<out>/runs/<trial>``), run by Tune on a
Ray instance started here (``--cpus`` CPUs; the default) or on a cluster (``--ray ADDRESS``,
the study folder then on a filesystem every node mounts). Tune prints its trial table while
they run and keeps its state in ``<out>/tune``; after a crash or Ctrl-C the same command with
``--resume`` keeps the finished trials and resumes the others from their runs' latest
checkpoints. At the end a summary table (each trial's last evaluation, env steps and
training wall time) is printed and written to ``<out>/summary.json``.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
from pathlib import Path
from typing import Any

from agents.cli import bounded_int
from agents.study.config import StudySpec, load_study, trial_name
from agents.study.trial import final_metrics, run_trial
from agents.training.checkpoints import atomic_write_json
from lipgym.errors import ConfigError

__all__ = ["build_parser", "main", "summary_rows"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m agents.study", description="A study's training runs as Ray Tune trials."
    )
    p.add_argument("config", help="the study file (YAML; see agents/study/example.yml)")
    p.add_argument(
        "--ray",
        default="local",
        metavar="ADDRESS",
        help="local (default): a Ray instance started here; or a cluster's address (auto, "
        "HOST:PORT, ray://HOST:PORT)",
    )
    p.add_argument(
        "--cpus",
        type=bounded_int(1, 1024, "CPUs"),
        default=os.cpu_count() or 1,
        help="CPUs of the local Ray instance (default: the CPU count)",
    )
    p.add_argument("--out", default=None, help="the study folder (default studies/<name>)")
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the study in the study folder: finished trials are kept, the others "
        "resume from their runs' latest checkpoints",
    )
    p.add_argument(
        "--max-concurrent",
        type=bounded_int(1, 1024, "trials"),
        default=None,
        help="trials running at once (default: as many as the CPUs allow)",
    )
    return p


def _tune_trial_name(trial) -> str:
    """Tune's name (and folder name) of a trial: the run directory's name."""
    return trial_name({k: v for k, v in trial.config.items()})


def summary_rows(spec: StudySpec, out: Path, errors: dict[str, str]) -> list[dict[str, Any]]:
    """Every trial's final numbers (:func:`agents.study.trial.final_metrics`), its seed and
    grid point; ``errors`` (trial name → Tune's error) marks the failed ones."""
    rows = []
    for trial in spec.trials():
        name = trial_name(trial)
        run_dir = out / "runs" / name
        row: dict[str, Any] = {"trial": name, **trial}
        if (run_dir / "config.json").exists():
            row.update(final_metrics(run_dir))
        else:
            row["status"] = "not started"
        if name in errors:
            row["error"] = errors[name]
        rows.append(row)
    return rows


def _print_summary(rows: list[dict[str, Any]], grid: list[str]) -> None:
    from rich.console import Console
    from rich.table import Table

    def num(v: Any, fmt: str) -> str:
        return "—" if v is None else format(v, fmt)

    table = Table(title=f"study summary: {len(rows)} trials (the last evaluation of each run)")
    for head in ("trial", "seed", *grid, "status", "env steps", "eval return", "eval length",
                 "eval dist m", "wall min", "resumed"):  # fmt: skip
        table.add_column(head, justify="left" if head in ("trial", "status") else "right")
    for r in rows:
        wall = r.get("wall_time_s")
        table.add_row(
            r["trial"],
            str(r["seed"]),
            *(str(r[k]) for k in grid),
            ("error: " if "error" in r else "") + str(r.get("status")),
            num(r.get("num_timesteps"), "d"),
            num(r.get("eval_return"), ".2f"),
            num(r.get("eval_length_steps"), ".0f"),
            num(r.get("eval_distance_m"), ".2f"),
            num(None if wall is None else wall / 60.0, ".2f"),
            str(r.get("resumed", 0)),
        )
    console = Console() if sys.stdout.isatty() else Console(width=160)
    console.print(table)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    """Parse ``argv``, run (or resume) the study, print and write its summary; its rows. Bad
    options or a bad study file exit 2 (argparse), naming the field."""
    p = build_parser()
    args = p.parse_args(argv)
    try:
        spec = load_study(args.config)
    except ConfigError as exc:
        p.error(str(exc))
    out = Path(args.out or Path("studies") / spec.name).resolve()
    tune_dir = out / "tune"
    if args.resume and not tune_dir.is_dir():
        p.error(f"--resume: no study in {out} (no {tune_dir.name}/ there)")
    if not args.resume and tune_dir.exists():
        p.error(f"--out {out} holds a study already: --resume continues it")
    import ray
    from ray import tune

    out.mkdir(parents=True, exist_ok=True)
    if not args.resume:
        shutil.copyfile(args.config, out / "study.yml")
    if args.ray == "local":
        ray.init(address="local", num_cpus=args.cpus, include_dashboard=False)
    else:
        ray.init(address=args.ray)
    try:
        trainable = tune.with_resources(
            tune.with_parameters(run_trial, spec=spec, out=str(out)), {"cpu": spec.cpus_per_trial}
        )
        if args.resume:
            if not tune.Tuner.can_restore(str(tune_dir)):
                p.error(f"--resume: {tune_dir} holds no Tune state to restore")
            tuner = tune.Tuner.restore(str(tune_dir), trainable, resume_errored=True)
        else:
            space = {"seed": tune.grid_search(list(spec.seeds))}
            space.update({k: tune.grid_search(list(v)) for k, v in spec.grid.items()})
            tuner = tune.Tuner(
                trainable,
                param_space=space,
                tune_config=tune.TuneConfig(
                    max_concurrent_trials=args.max_concurrent,
                    trial_name_creator=_tune_trial_name,
                    trial_dirname_creator=_tune_trial_name,
                ),
                run_config=tune.RunConfig(
                    name=tune_dir.name,
                    storage_path=str(out),
                    failure_config=tune.FailureConfig(max_failures=spec.max_failures),
                ),
            )
        results = tuner.fit()
        errors = {
            trial_name({k: r.config[k] for k in ["seed", *spec.grid]}): str(r.error)
            for r in results
            if r.error is not None
        }
    finally:
        ray.shutdown()
    rows = summary_rows(spec, out, errors)
    _print_summary(rows, sorted(spec.grid))
    atomic_write_json(out / "summary.json", {"study": spec.name, "trials": rows})
    print(f"wrote {out / 'summary.json'}")
    if errors:
        print(f"{len(errors)} trial(s) failed: {sorted(errors)}", file=sys.stderr)
        sys.exit(1)
    return rows
