"""Evaluate residual-policy checkpoints against the plan-only controller on fixed scenarios.

    python evaluate.py [RUN_DIR_OR_CHECKPOINT ...] [--suite all|flat|speed|push|mismatch|rough,...]
        [--episodes N] [--seed S] [--workers W] [--json out.json] [--csv out.csv] [--plot DIR]
        [--video DIR] [--env-kwargs JSON|k=v ...] [--max-episode-steps N]

Each checkpoint (a run directory of train.py, or a model zip in one) is loaded with its
VecNormalize frozen (``training=False``, ``norm_reward=False``), checked against the evaluation
env (observation/action spaces: a mismatch is a :class:`CheckpointError`) and its training config
(``config.json`` ``env_config``) compared field by field with each scenario's (differences are
reported, the run goes on; the fields a scenario sets itself are expected and not reported). The
plan-only baseline (``PlanOnlyAgent``, zero residual) always runs on the same scenarios and seeds.
With no checkpoint given, the shipped one under ``checkpoints/`` (:data:`SHIPPED_CHECKPOINTS`) is
evaluated if there is one, else only plan-only; with no arguments at all, on every suite, 20
episodes per scenario (and per push level), one worker per CPU. Each checkpoint acts through the
control interface it was trained with (``agents.evaluation.INTERFACE_FIELDS`` of its training
config: ``prior``, ``action`` and their scales) and on the controller it was trained on top of
(``PRIOR_FIELDS``: every controller option away from its default, e.g. the online step
adjustment and its timing, or a stabilizer gain; the step adjustment's ``enabled`` always),
unless ``--env-kwargs`` sets them. When a checkpoint acts on a controller other than the one every
agent gets, a second baseline runs beside ``plan-only`` (the controller as registered): plan-only
on the checkpoint's own controller, zero residual, one per distinct controller, named by what it
sets (``plan-only+step-adjust`` with the step adjustment on, then the options beyond
``enabled``, e.g. ``plan-only+step-adjust(step_timing=True,timing_lateral=False)``), so the
table shows both what the residual adds to its own controller and what it gives over the
registered one (``--step-adjust-baseline`` / ``--no-step-adjust-baseline`` force it).

Suites (scenarios: see :mod:`agents.evaluation`): ``flat`` (the default command range of
G1Walk-v0, 1000 steps = 20 s), ``speed`` (``speed-0.1`` … ``speed-0.6``: forward command in m/s),
``push`` (``push-sagittal``, ``push-lateral``: 0.25 m/s forward, one 0.1 s push at 3.379 s,
30 % into the single support of the 4th step, the episode ends 3 s later; impulses 2–20 N·s swept
with ``--episodes`` episodes per level, alternating forward/backward or left/right),
``mismatch`` (``mismatch-torso+20%``, ``mismatch-friction-0.4``, ``mismatch-kp-20%``: one
parameter off, the other randomization ranges pinned to nominal), ``rough`` (``terrain="rough"``;
skipped with the reason if the env does not implement it). ``--max-episode-steps N`` caps every
scenario's episode length (quick checks; an evaluation-protocol setting, not reported as a
config mismatch); ``--env-kwargs`` sets evaluation env options (reported if they differ from the
training config), e.g. ``action=plan`` for a checkpoint trained with plan actions.

Episode ``i`` of every agent, scenario and push level uses the env seed ``episode_seed(S, i)`` and
a fresh env, so ``--workers W`` (forked processes, each loading its own model) gives results
identical to ``--workers 1``.

Cost on the 2-core dev machine (an env step ≈ 2.5–4 ms): ``flat`` with 10 episodes for plan-only
and one checkpoint ≈ 75 s with 2 workers; ``push`` with 2 episodes per level ≈ 65 s; videos
≈ 0.12 s per frame (25 fps: ≈ 1 min per 20 s episode).
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("MUJOCO_GL", "egl")  # offscreen video; before mujoco is imported

import gymnasium as gym
import numpy as np

from agents.checkpoints import CheckpointError, atomic_write_json, last_checkpoints
from agents.compare import vs_plan_only
from agents.evaluation import (
    EVAL_ENV,
    SUITES,
    AgentSpec,
    Scenario,
    agent_interface,
    aggregate,
    baseline_agents,
    build_suite,
    clear_cache,
    config_as_json,
    config_diff,
    dotted,
    episode_seed,
    init_worker,
    load_checkpoints,
    make_env,
    print_report,
    run_episode,
    unique_names,
    versions,
    write_csv,
    write_plots,
)
from lipgym.envs import make_config
from lipgym.robots import G1, load_model

#: Where a shipped checkpoint lives: a run directory (``config.json`` + model) or subdirectories
#: that are run directories. Evaluated when no checkpoint is given on the command line.
SHIPPED_CHECKPOINTS = Path(__file__).resolve().parent / "checkpoints"

_STATE: dict[str, Any] = {}  # set before the workers fork: robot, agents, scenarios, overrides


def shipped_checkpoints(root: Path = SHIPPED_CHECKPOINTS) -> list[Path]:
    """The run directories under ``root`` (itself if it is one); [] if there are none."""
    if not root.is_dir():
        return []
    if (root / "config.json").exists():
        return [root]
    return sorted(p for p in root.iterdir() if p.is_dir() and (p / "config.json").exists())


def episode_overrides(
    scenario: Scenario, level: int | None, index: int, agent: AgentSpec | None = None
) -> dict[str, Any]:
    """The agent's control interface, then the user's env kwargs, then the scenario's
    overrides, then the episode-length cap."""
    out = {
        **agent_interface(agent),
        **_STATE["env_kwargs"],
        **scenario.episode_overrides(level, index),
    }
    cap = _STATE["max_steps"]
    if cap is not None:
        out["max_episode_steps"] = min(out.get("max_episode_steps", cap), cap)
    return out


def _run_job(job: tuple[int, int, int | None, int]) -> dict[str, Any]:
    a, s, level, index = job
    scenario: Scenario = _STATE["scenarios"][s]
    agent = _STATE["agents"][a]
    rec = run_episode(
        agent,
        scenario.env_id,
        episode_overrides(scenario, level, index, agent),
        episode_seed(_STATE["seed"], index),
        robot=_STATE["robot"],
    )
    return {**rec, "agent": a, "scenario": s, "level": level, "index": index}


def _run_jobs(jobs: list, workers: int) -> list[dict[str, Any]]:
    import multiprocessing

    import torch

    if workers <= 1:
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as in the workers: the same floating-point results
        try:
            clear_cache()
            return [_run_job(j) for j in jobs]
        finally:
            torch.set_num_threads(threads)
    with multiprocessing.get_context("fork").Pool(workers, initializer=init_worker) as pool:
        return pool.map(_run_job, jobs, chunksize=1)


def _skip_reason(scenario: Scenario) -> str | None:
    """Why an optional scenario cannot run here (None: it can)."""
    try:
        env = make_env(scenario.env_id, episode_overrides(scenario, 0, 0), _STATE["robot"])
        try:
            env.reset(seed=0)
            cfg = env.unwrapped.config
            if cfg.perturbation.terrain == "rough" and env.unwrapped.model.nhfield == 0:
                return (
                    "terrain='rough' is accepted by the config but not implemented: the env "
                    "builds no heightfield (model.nhfield == 0), it would walk on flat ground"
                )
        finally:
            env.close()
    except (NotImplementedError, ValueError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def mismatches(agent: AgentSpec, scenarios: list[Scenario]) -> list[dict[str, Any]]:
    """The agent's training config vs each scenario's, grouped: ``[{field, trained, evaluated,
    scenarios}]``; fields a scenario (or ``--max-episode-steps``) sets are not compared."""
    if agent.env_config is None:
        return []
    grouped: dict[tuple, dict[str, Any]] = {}
    for sc in scenarios:
        own = sc.episode_overrides(0 if sc.levels else None, 0)
        exempt = {dotted(k) for k in own}
        if _STATE["max_steps"] is not None:
            exempt.add("max_episode_steps")
        kwargs = {**(gym.spec(sc.env_id).kwargs or {}), **episode_overrides(sc, 0, 0, agent)}
        diffs = config_diff(agent.env_config, config_as_json(make_config(None, **kwargs)), exempt)
        if agent.env and agent.env != sc.env_id:
            diffs.insert(0, {"field": "env", "trained": agent.env, "evaluated": sc.env_id})
        for d in diffs:
            key = (d["field"], repr(d["trained"]), repr(d["evaluated"]))
            grouped.setdefault(key, {**d, "scenarios": []})["scenarios"].append(sc.name)
    return list(grouped.values())


def evaluate(
    checkpoints: list[str | Path],
    suite: str = "flat",
    episodes: int = 10,
    seed: int = 0,
    workers: int = 1,
    env_kwargs: dict[str, Any] | None = None,
    max_episode_steps: int | None = None,
    step_adjust_baseline: bool | None = None,
) -> dict[str, Any]:
    """Run the evaluation; the report (the JSON layout).

    ``step_adjust_baseline``: also run plan-only with the controller's step adjustment; None:
    when a checkpoint acts on top of it (:func:`agents.evaluation.baseline_agents`)."""
    if episodes < 1:
        raise ValueError(f"--episodes must be >= 1, got {episodes}")
    t0 = time.perf_counter()
    robot = load_model(G1)
    _STATE.update(
        robot=robot, seed=int(seed), env_kwargs=dict(env_kwargs or {}), max_steps=max_episode_steps
    )
    base_kwargs = {**(gym.spec(EVAL_ENV).kwargs or {}), **_STATE["env_kwargs"]}
    base = make_config(None, **base_kwargs)
    torso = robot.model.body("torso_link").id
    scenarios = [
        sc
        for name in suite.split(",")
        for sc in build_suite(
            name.strip(),
            base,
            torso_mass=float(robot.model.body_mass[torso]),
            friction=float(robot.model.geom_friction[robot.floor_geom_id, 0]),
            physics_dt=float(robot.model.opt.timestep),
        )
    ]
    _STATE["scenarios"] = scenarios
    loaded, interfaces = load_checkpoints(checkpoints, robot, _STATE["env_kwargs"])
    agents = unique_names(
        baseline_agents(interfaces, _STATE["env_kwargs"], step_adjust_baseline) + loaded
    )
    _STATE["agents"] = agents
    skipped = {}
    for sc in scenarios:
        reason = _skip_reason(sc) if sc.optional else None
        if reason:
            skipped[sc.name] = reason
    live = [i for i, sc in enumerate(scenarios) if sc.name not in skipped]
    jobs = [
        (a, s, level, i)
        for s in live
        for a in range(len(agents))
        for level in (range(len(scenarios[s].levels)) if scenarios[s].levels else [None])
        for i in range(episodes)
    ]
    records = _run_jobs(jobs, workers)
    results = []
    for s in live:
        for a, agent in enumerate(agents):
            eps = [r for r in records if r["agent"] == a and r["scenario"] == s]
            results.append(
                {"agent": agent.name, "scenario": scenarios[s].name, **aggregate(eps, scenarios[s])}
            )
    report = {
        "results": results,
        "suite": suite,
        "seed": int(seed),
        "episodes_per_scenario": episodes,
        "episode_seeds": [episode_seed(seed, i) for i in range(episodes)],
        "workers": workers,
        "env_kwargs": _STATE["env_kwargs"],
        "max_episode_steps": max_episode_steps,
        "agents": [{**a.describe(), "interface": agent_interface(a)} for a in agents],
        "config_mismatches": {
            a.name: mismatches(a, [scenarios[s] for s in live]) for a in agents if a.path
        },
        "scenarios": [sc.describe() for sc in scenarios],
        "skipped": [{"scenario": k, "reason": v} for k, v in skipped.items()],
        "versions": versions(),
        "wall_s": time.perf_counter() - t0,
    }
    report["vs_plan_only"] = vs_plan_only(report)
    return report


def write_videos(report: dict[str, Any], out: str | Path, fps: int = 25) -> list[Path]:
    """One episode (episode 0; the middle impulse level of a push sweep) per agent and scenario,
    rendered in ``rgb_array`` mode at ``fps`` (every 50/fps-th env step), as mp4."""
    import imageio.v3 as iio

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    by_name = {sc.name: sc for sc in _STATE["scenarios"]}
    done = {r["scenario"] for r in report["results"]}
    for sc in (by_name[n] for n in by_name if n in done):
        level = len(sc.levels) // 2 if sc.levels else None
        for agent in _STATE["agents"]:
            frames: list = []
            overrides = episode_overrides(sc, level, 0, agent)
            run_episode(
                agent,
                sc.env_id,
                overrides,
                episode_seed(_STATE["seed"], 0),
                robot=_STATE["robot"],
                frames=frames,
                frame_every=max(1, round(50 / fps)),
            )
            stem = re.sub(r"[^A-Za-z0-9._+-]+", "_", f"{agent.name}_{sc.name}")
            written.append(out / f"{stem}.mp4")
            iio.imwrite(written[-1], np.stack(frames), fps=fps, codec="libx264")
    return written


def _checkpoint_count(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(
            f"must be an integer >= 1 (checkpoints per run), got {text!r}"
        )
    return n


def _suite_list(text: str) -> str:
    names = [n.strip() for n in text.split(",")]
    bad = [n for n in names if n not in (*SUITES, "all")]
    if bad or not names:
        raise argparse.ArgumentTypeError(
            f"unknown suite(s) {bad}; known: {', '.join([*SUITES, 'all'])} (comma-separated)"
        )
    return ",".join(names)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkpoints", nargs="*", help="run directories or model zips")
    p.add_argument(
        "--suite",
        default="all",
        type=_suite_list,
        help=f"one of {', '.join([*SUITES, 'all'])}, or a comma list (push,mismatch); default: all",
    )
    p.add_argument(
        "--episodes", type=int, default=20, help="per scenario (per push level); default 20"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        help="parallel processes (fork); default: the CPU count",
    )
    p.add_argument("--json", help="write the report here")
    p.add_argument("--csv", help="write the result table here")
    p.add_argument("--plot", help="write plots into this directory")
    p.add_argument("--video", help="write one mp4 per agent and scenario into this directory")
    p.add_argument("--env-kwargs", nargs="*", default=None, help="JSON or key=value items")
    p.add_argument("--max-episode-steps", type=int, default=None, help="cap episode length")
    sa = p.add_mutually_exclusive_group()
    sa.add_argument(
        "--step-adjust-baseline",
        dest="step_adjust_baseline",
        action="store_true",
        default=None,
        help="also run plan-only on each checkpoint's own controller (its step adjustment and "
        "other options it was trained with; default: when one differs from the shared one)",
    )
    sa.add_argument(
        "--no-step-adjust-baseline",
        dest="step_adjust_baseline",
        action="store_false",
        help="never run plan-only on the checkpoints' own controller",
    )
    p.add_argument(
        "--last",
        type=_checkpoint_count,
        default=None,
        metavar="N",
        help="each run directory given stands for its last N periodic checkpoints "
        "(checkpoints/step_<n>.zip), e.g. the candidates of a selection rule",
    )
    p.add_argument("--quiet", action="store_true", help="no table")
    return p


def main(argv: list[str] | None = None) -> dict[str, Any]:
    args = build_parser().parse_args(argv)
    from train import parse_env_kwargs

    ckpts = args.checkpoints or shipped_checkpoints()
    if args.last is not None:
        ckpts = [
            c
            for path in ckpts
            for c in (last_checkpoints(path, args.last) if Path(path).is_dir() else [path])
        ]
    report = evaluate(
        ckpts,
        suite=args.suite,
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        env_kwargs=parse_env_kwargs(args.env_kwargs),
        max_episode_steps=args.max_episode_steps,
        step_adjust_baseline=args.step_adjust_baseline,
    )
    if not args.quiet:
        print_report(report)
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


if __name__ == "__main__":
    try:
        main()
    except CheckpointError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
