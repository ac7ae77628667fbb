"""One study trial as a Ray Tune function trainable: ``train.py``'s own main on the trial's run
directory, in a process of its own, resumed from the run's latest checkpoint where an earlier
attempt left one.

The training runs as ``python -m agents.training`` (the main thread of a fresh process: its
SIGTERM handling, its fork-started env workers, its torch threads), not in Tune's trial thread.
It gets SIGTERM when the trial's worker process dies (Linux ``PR_SET_PDEATHSIG``), so a
stopped or lost trial still saves a final checkpoint. While it trains, each new evaluation of
the run (``eval/evaluations.npz``) is reported to Tune; the last report holds the run's final
numbers (:func:`final_metrics`).
"""

from __future__ import annotations

import ctypes
import fcntl
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.study.config import StudySpec, trial_argv, trial_name, write_hyperparams
from agents.training.checkpoints import find_checkpoint, read_run_config
from lipgym.errors import CheckpointError

__all__ = ["POLL_S", "final_metrics", "run_trial"]

#: how often a running trial looks for a new evaluation of its run (s)
POLL_S = 2.0


def _evaluations(run_dir: Path) -> list[dict[str, Any]]:
    """The run's evaluations so far: ``[{timesteps, eval_return, eval_length_steps,
    eval_distance_m}]`` (means over the evaluation episodes)."""
    path = run_dir / "eval" / "evaluations.npz"
    if not path.exists():
        return []
    try:
        ev = np.load(path)
        walk = np.load(run_dir / "eval" / "walk.npz", allow_pickle=True)
        dist = [float(np.mean(d)) if len(d) else None for d in walk["distance_m"]]
    except (OSError, ValueError, KeyError):  # a file being written: next poll
        return []
    out = []
    for i, t in enumerate(ev["timesteps"]):
        out.append(
            {
                "timesteps": int(t),
                "eval_return": float(np.mean(ev["results"][i])),
                "eval_length_steps": float(np.mean(ev["ep_lengths"][i])),
                "eval_distance_m": dist[i] if i < len(dist) else None,
            }
        )
    return out


def final_metrics(run_dir: Path) -> dict[str, Any]:
    """The run's final numbers: its last evaluation, status, env steps and training wall time
    (``config.json``'s ``wall_time_s``, summed over resumed parts, in s)."""
    cfg = read_run_config(run_dir)
    evals = _evaluations(run_dir)
    return {
        **(evals[-1] if evals else {}),
        "status": cfg.get("status"),
        "num_timesteps": cfg.get("num_timesteps"),
        "wall_time_s": cfg.get("wall_time_s"),
        "resumed": len(cfg.get("resumed", [])),
        "run_dir": str(run_dir),
    }


try:  # resolved here, not in the forked child: it only calls it
    _PRCTL = ctypes.CDLL(None).prctl
except (OSError, AttributeError):  # not Linux: a lost trial's training runs on to its end
    _PRCTL = None


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the thread that started it ends (Linux)."""
    if _PRCTL is not None:
        _PRCTL(1, int(signal.SIGTERM))  # PR_SET_PDEATHSIG


def _argv(spec: StudySpec, trial: dict[str, Any], run_dir: Path) -> list[str] | None:
    """The trial's train.py arguments: a fresh run, or ``--resume`` from the latest checkpoint
    an earlier attempt wrote; None if the run has finished already."""
    argv = trial_argv(spec, trial, run_dir)
    if (run_dir / "config.json").exists():
        if read_run_config(run_dir).get("status") == "finished":
            return None
        try:
            find_checkpoint(run_dir, latest=True)
            return [*argv, "--resume", str(run_dir)]
        except CheckpointError:  # nothing to resume from: start it again
            shutil.rmtree(run_dir)
    write_hyperparams(spec, trial, run_dir)
    return argv


def run_trial(config: dict[str, Any], spec: StudySpec, out: str) -> None:
    """Tune's function trainable: train the trial ``config`` (``{"seed", **grid point}``) of
    ``spec`` into ``<out>/runs/<trial name>`` and report its evaluations to Tune.

    Raises:
        RuntimeError: ``out`` is not visible on this node (a cluster needs the study folder on
            a filesystem every node mounts), or the training failed (its log is named).
    """
    from ray import tune

    root = Path(out)
    if not root.is_dir():
        raise RuntimeError(
            f"the study folder {root} does not exist on node {socket.gethostname()}: on a "
            "cluster it must be on a filesystem every node mounts (--out)"
        )
    trial = {k: config[k] for k in ["seed", *sorted(spec.grid)]}
    run_dir = root / "runs" / trial_name(trial)
    run_dir.mkdir(parents=True, exist_ok=True)
    with open(run_dir.parent / f".{run_dir.name}.lock", "w") as lock:
        # an earlier attempt's training (its worker lost) may still be saving: wait for it
        fcntl.flock(lock, fcntl.LOCK_EX)
        argv = _argv(spec, trial, run_dir)
        if argv is not None:
            _train(argv, run_dir, lock.fileno())
    tune.report(final_metrics(run_dir))


def _train(argv: list[str], run_dir: Path, lock_fd: int) -> None:
    """Run train.py's main on ``argv`` in a child process (holding the trial's lock until it
    ends), reporting each new evaluation of ``run_dir`` to Tune."""
    from ray import tune

    log = run_dir / "train.log"
    cmd = [sys.executable, "-m", "agents.training", *argv]
    reported = 0
    with open(log, "a") as fh:
        proc = subprocess.Popen(
            cmd, stdout=fh, stderr=subprocess.STDOUT, pass_fds=(lock_fd,),
            preexec_fn=_die_with_parent,
        )  # fmt: skip
        try:
            while proc.poll() is None:
                time.sleep(POLL_S)
                for row in _evaluations(run_dir)[reported:]:
                    tune.report(row)
                    reported += 1
        finally:
            if proc.poll() is None:
                proc.terminate()
                proc.wait()
    if proc.returncode != 0:
        raise RuntimeError(f"training of {run_dir} exited {proc.returncode}: see {log}")
