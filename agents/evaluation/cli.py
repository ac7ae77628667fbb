"""``evaluate.py``: residual-policy checkpoints against the plan-only controller on fixed
scenarios.

    python evaluate.py [RUN_DIR_OR_CHECKPOINT ...]
        [--suite all|flat|speed|push|mismatch|rough|push-fixed-phase|envelope,...]
        [--episodes N] [--seed S] [--workers W] [--json out.json] [--csv out.csv] [--plot DIR]
        [--video DIR] [--env-kwargs JSON|k=v ...] [--max-episode-steps N] [--last N]

Each checkpoint (a run directory of train.py, or a model zip in one) is loaded with its
VecNormalize frozen (``training=False``, ``norm_reward=False``), checked against the evaluation
env (observation/action spaces: a mismatch is a :class:`lipgym.errors.CheckpointError`, exit 2)
and its training config (``config.json`` ``env_config``) compared field by field with each
scenario's (differences are reported, the run goes on; the fields a scenario sets itself are
expected and not reported). The plan-only baseline (zero residual on the registered controller)
always runs on the same scenarios and seeds. With no checkpoint given, the shipped ones under
``checkpoints/`` are evaluated (``--plan-only``: none). Each checkpoint acts through the control
interface it was trained with (``prior``, ``action`` and their scales) and on the controller it
was trained on top of (its preset, e.g. ``step-timing-dcm4``, or any controller options away
from the defaults), unless ``--env-kwargs`` sets them; a second baseline, plan-only on that
controller, runs beside ``plan-only`` and is named by its preset (``plan-only(step-timing-dcm4)``),
so the table shows what the residual adds to its own prior and what it gives over the registered
controller (``--own-baseline`` / ``--no-own-baseline`` force it).

Suites (:mod:`agents.evaluation.scenarios`): ``flat`` (the default command range of
G1Walk-v0, 1000 steps = 20 s), ``speed`` (``speed-0.1`` … ``speed-0.6``: forward command in m/s),
``push`` (the push benchmark: 0.25 m/s forward (``--push-speed``), one 0.1 s push per episode at
a random instant of a stride and in a random direction, the same draws for every agent and
level, ``--push-episodes`` per level (24), levels from 2 N·s in steps of 2 until survival is 0
at two consecutive levels; a logistic J50 with its bootstrap CI, pooled and per direction
sector, and the paired comparison with plan-only), ``mismatch`` (torso mass +20 %, friction
0.4, PD gains −20 %), ``rough`` (``terrain="rough"``), and ``push-fixed-phase`` (the sweeps at
one instant, 30 % into the 4th single support: ``push-sagittal``, ``push-lateral``, 2–20 N·s,
``--episodes`` per level; not in ``all``). ``all`` is the standard set (flat, speed, push,
mismatch, rough); ``envelope`` (not in ``all``; ``--suite all,envelope`` runs both) holds the
commands and perturbations past the analytical controller's envelope: ``speed-0.7`` …
``speed-1`` (straight, 30 s), ``sideways-0.3``, ``turning-1``, ``rough-3cm-0.3`` and
``rough-3cm-0.5``, ``push-0.5`` (the push benchmark at 0.5 m/s, its own J50 and paired
comparison beside ``push``'s), and ``mismatch-kp-60%``, ``mismatch-friction-0.2``,
``mismatch-latency-2`` (two control ticks of actuator latency), pooled into their own figure
apart from the standard mismatch's. A command an agent's controller cannot plan (an old
preset's fixed 0.8 s steps at 0.9 m/s) is reported as not plannable for that agent, with the
env's message (the report's ``not_plannable``); the others run it. Every survival rate carries
its Wilson interval, the walking errors a bootstrap CI. ``--quick``: 3 episodes, 8 push draws,
levels 4 N·s apart.
Episode ``i`` of every agent, scenario and level has the env seed ``episode_seed(S, i)``, so the
comparison is paired and ``--workers W`` gives the results of ``--workers 1``; so does
``--ray [ADDRESS]`` (each episode a Ray task, on a Ray instance started here or on a cluster,
:mod:`agents.evaluation.ray_executor`; the report's ``executor`` records where they ran and
which were retried after a worker died). ``--batch B`` (default 16) runs up to B episodes of one
agent, scenario and level at once in each worker, the robots of one batched vector env: the
same records as one env per episode (``--batch 1``), in a fraction of the time. Progress
(episodes done / total, ETA) goes to stderr.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import os
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.cli import (
    add_env_kwargs,
    add_trust_pickle,
    bounded_int,
    env_kwargs_from_args,
    run_command,
)
from agents.evaluation.loading import shipped_checkpoints
from agents.evaluation.report import print_report, write_csv, write_plots
from agents.evaluation.runner import DEFAULT_BATCH, evaluate, write_videos
from agents.evaluation.scenarios import (
    ENVELOPE_PUSH_SPEED,
    EVAL_ENV,
    PUSH_EPISODES,
    PUSH_LEVEL_STEP,
    PUSH_SPEED,
    SUITES,
)
from agents.training.checkpoints import atomic_write_json, last_checkpoints
from lipgym.envs.command import COMMAND_LIMITS

__all__ = ["SHIPPED_CHECKPOINTS", "build_parser", "executor_line", "main"]

#: ``--quick``: the push benchmark's episodes per level and level spacing (N·s)
QUICK_PUSH_EPISODES = 8
QUICK_LEVEL_STEP = 4.0

#: the repository's ``checkpoints/`` (``agents`` is installed in editable mode from the clone):
#: evaluated when no checkpoint is given on the command line
SHIPPED_CHECKPOINTS = Path(__file__).resolve().parents[2] / "checkpoints"


def _suite_list(text: str) -> str:
    names = [n.strip() for n in text.split(",")]
    bad = [n for n in names if n not in (*SUITES, "all")]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown suite(s) {bad}; known: {', '.join([*SUITES, 'all'])} (comma-separated)"
        )
    return ",".join(names)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="evaluate.py", description="Evaluate checkpoints against plan-only on fixed scenarios."
    )
    p.add_argument("checkpoints", nargs="*", help="run directories or model zips")
    p.add_argument(
        "--suite",
        default="all",
        type=_suite_list,
        help=f"one of {', '.join([*SUITES, 'all'])}, or a comma list (push,mismatch); "
        "all: the standard set (flat, speed, push, mismatch, rough); envelope (not in all): "
        "the commands and perturbations past the analytical controller's envelope; "
        "default: all",
    )
    p.add_argument(
        "--episodes",
        type=bounded_int(1, 10_000, "episodes per scenario"),
        default=None,
        help="per scenario (per level of the fixed-phase push sweeps), 1-10000; default 20",
    )
    p.add_argument(
        "--push-episodes",
        type=bounded_int(1, 10_000, "episodes per push level"),
        default=None,
        help=f"the push benchmark's episodes (draws of phase and direction) per impulse level, "
        f"1-10000; default {PUSH_EPISODES}",
    )
    p.add_argument(
        "--push-speed",
        type=float,
        default=PUSH_SPEED,
        help=f"forward command of the push suites (m/s); default {PUSH_SPEED} (the "
        f"envelope's push-{ENVELOPE_PUSH_SPEED:g} walks at {ENVELOPE_PUSH_SPEED:g})",
    )
    p.add_argument(
        "--quick",
        action="store_true",
        help=f"a check, not a measurement: 3 episodes per scenario, {QUICK_PUSH_EPISODES} per "
        f"push level, push levels {QUICK_LEVEL_STEP:g} N·s apart (unless given)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--workers",
        type=bounded_int(1, 256, "worker processes"),
        default=os.cpu_count() or 1,
        help="parallel processes (fork), 1-256; default: the CPU count",
    )
    p.add_argument(
        "--batch",
        type=bounded_int(1, 256, "episodes at once"),
        default=DEFAULT_BATCH,
        help="episodes of one agent, scenario and level run at once in a worker, as the "
        f"robots of one batched vector env, 1-256 (1: one env each); default {DEFAULT_BATCH}",
    )
    p.add_argument("--json", help="write the report here")
    p.add_argument("--csv", help="write the result table here")
    p.add_argument("--plot", help="write plots into this directory")
    p.add_argument("--video", help="write one mp4 per agent and scenario into this directory")
    add_env_kwargs(p)
    p.add_argument(
        "--max-episode-steps",
        type=bounded_int(1, None, "env steps"),
        default=None,
        help="cap every episode's length (quick checks)",
    )
    own = p.add_mutually_exclusive_group()
    own.add_argument(
        "--own-baseline",
        "--step-adjust-baseline",
        dest="own_baseline",
        action="store_true",
        default=None,
        help="also run plan-only on each checkpoint's own controller (its preset; default: "
        "when it differs from the shared one)",
    )
    own.add_argument(
        "--no-own-baseline",
        "--no-step-adjust-baseline",
        dest="own_baseline",
        action="store_false",
        help="never run plan-only on the checkpoints' own controller",
    )
    p.add_argument(
        "--last",
        type=bounded_int(1, None, "checkpoints per run"),
        default=None,
        metavar="N",
        help="each run directory given stands for its last N periodic checkpoints "
        "(checkpoints/step_<n>.zip), e.g. the candidates of a selection rule",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="local",
        default=None,
        metavar="ADDRESS",
        help="run every episode as a Ray task (the ray extra): alone, on a Ray instance started "
        "here with --workers CPUs; with an address (auto, HOST:PORT, ray://HOST:PORT) on that "
        "cluster, all of its CPUs",
    )
    add_trust_pickle(p)
    p.add_argument(
        "--plan-only",
        action="store_true",
        help="plan-only alone (on the controller --env-kwargs sets): no checkpoint, not even "
        "the shipped ones",
    )
    p.add_argument("--quiet", action="store_true", help="no table, no progress")
    return p


def executor_line(info: dict[str, Any]) -> str:
    """One line on where the episodes ran: the pool, or Ray's cluster, tasks and retries."""
    if info["kind"] != "ray":
        batch = info.get("batch", 1)
        at_once = f", up to {batch} at once" if batch > 1 else ""
        return f"episodes: {info['kind']}, {info['workers']} worker(s){at_once}"
    line = (
        f"episodes: {info['tasks']} Ray tasks on {info['address']} ({info['nodes']} node(s), "
        f"{info['cpus']:g} CPUs), {info['attempts']} attempts"
    )
    if info["retries"]:
        jobs = ", ".join(str(tuple(r["job"])) for r in info["retried"])
        line += f"; {info['retries']} retried after its worker died (jobs {jobs})"
    return line


def main(argv: list[str] | None = None) -> dict[str, Any]:
    """Parse ``argv``, run the evaluation, print and write its outputs; the report."""
    p = build_parser()
    args = p.parse_args(argv)
    env_kwargs = env_kwargs_from_args(p, args.env_kwargs, gym.spec(EVAL_ENV).kwargs)
    lo, hi = COMMAND_LIMITS["vx"]
    if not (math.isfinite(args.push_speed) and lo <= args.push_speed <= hi):
        p.error(f"--push-speed must be in [{lo:g}, {hi:g}] m/s, got {args.push_speed}")
    if args.ray is not None and importlib.util.find_spec("ray") is None:
        p.error('--ray needs Ray: pip install -e ".[ray]"')
    if args.ray is not None and not args.ray.strip():
        p.error("--ray: an empty address (leave it out for a Ray instance started here)")
    quick = args.quick
    episodes = args.episodes or (3 if quick else 20)
    push_episodes = args.push_episodes or (QUICK_PUSH_EPISODES if quick else PUSH_EPISODES)
    if args.plan_only and args.checkpoints:
        p.error("--plan-only evaluates no checkpoint; leave out the checkpoints or the flag")
    ckpts = [] if args.plan_only else args.checkpoints or shipped_checkpoints(SHIPPED_CHECKPOINTS)
    if args.last is not None:
        ckpts = [
            c
            for path in ckpts
            for c in (last_checkpoints(path, args.last) if Path(path).is_dir() else [path])
        ]
    try:
        report = evaluate(
            ckpts,
            suite=args.suite,
            episodes=episodes,
            push_episodes=push_episodes,
            push_speed=args.push_speed,
            push_level_step=QUICK_LEVEL_STEP if quick else PUSH_LEVEL_STEP,
            seed=args.seed,
            workers=args.workers,
            env_kwargs=env_kwargs,
            max_episode_steps=args.max_episode_steps,
            own_baseline=args.own_baseline,
            progress=not args.quiet,
            trust_pickle=args.trust_pickle,
            ray=args.ray,
            batch=args.batch,
        )
    except ConnectionError as exc:  # --ray ADDRESS: no cluster there
        p.error(f"--ray {args.ray}: {exc}")
    if not args.quiet:
        print_report(report)
        print(executor_line(report["executor"]))
    if args.json:
        atomic_write_json(args.json, report)
    if args.csv:
        write_csv(report, args.csv)
    if args.plot:
        for path in write_plots(report, args.plot):
            print(f"wrote {path}")
    if args.video:
        for path in write_videos(report, args.video):
            print(f"wrote {path}")
    return report


def run(argv: list[str] | None = None) -> None:
    """The script: :func:`main`, a :class:`CheckpointError` as exit status 2."""
    run_command(main, argv)
