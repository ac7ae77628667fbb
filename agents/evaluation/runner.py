"""The evaluation run: every agent on every scenario's episodes, in worker processes.

Episode ``i`` of every agent, scenario and push level uses the env seed ``episode_seed(S, i)``
and a fresh env, so ``workers=W`` (forked processes, each loading its own model) gives results
identical to ``workers=1``, and the order the episodes finish in does not matter. With
``batch=B`` > 1 the episodes of one agent, scenario and level run up to B at once, the robots of
one batched vector env (:func:`~agents.evaluation.episode.run_episodes`): the same records, in
a fraction of the time.

A command an agent's controller cannot plan (the env raises
:class:`lipgym.gait.cadence.UnplannableCommand` building or resetting an episode's env: an old
preset's fixed 0.8 s steps at 0.9 m/s) does not stop the run: that agent's scenario is reported
as not plannable (the report's ``not_plannable``: agent, scenario and the env's message) and
left out of its results; the other agents run it. An optional scenario the env rejects for every
agent (``skipped``) is not run at all.
"""

from __future__ import annotations

import contextlib
import re
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from agents.evaluation.compare import pooled_results, push_comparisons, vs_plan_only
from agents.evaluation.configs import config_as_json, config_diff, dotted
from agents.evaluation.episode import make_env, run_episode, run_episodes
from agents.evaluation.loading import clear_cache, init_worker, load_checkpoints
from agents.evaluation.metrics import aggregate
from agents.evaluation.priors import agent_interface, baseline_agents, config_of, with_shared
from agents.evaluation.scenarios import (
    PUSH_EPISODES,
    PUSH_LEVEL_STEP,
    PUSH_SPEED,
    Scenario,
    build_suite,
    episode_seed,
    sweep_done,
)
from agents.evaluation.specs import AgentSpec, unique_names
from agents.versions import versions
from lipgym.envs import WalkEnvConfig
from lipgym.gait.cadence import UnplannableCommand
from lipgym.robots import G1, load_model

__all__ = [
    "DEFAULT_BATCH",
    "agent_config",
    "episode_overrides",
    "evaluate",
    "mismatches",
    "write_videos",
]

_STATE: dict[str, Any] = {}  # set before the workers fork: robot, agents, scenarios, overrides


def agent_config(env_id: str, agent: AgentSpec | None) -> WalkEnvConfig:
    """The env config ``agent`` walks in before a scenario's overrides: ``env_id``'s, the
    agent's control interface and controller, the user's env kwargs (its gait times the
    scenario's pushes)."""
    return config_of(with_shared(agent_interface(agent), _STATE["env_kwargs"]), env_id)


def episode_overrides(
    scenario: Scenario, level: int | None, index: int, agent: AgentSpec | None = None
) -> dict[str, Any]:
    """The agent's control interface, then the user's env kwargs, then the scenario's
    overrides (a push timed in the agent's own gait), then the episode-length cap."""
    out = {
        **with_shared(agent_interface(agent), _STATE["env_kwargs"]),
        **scenario.episode_overrides(level, index, agent_config(scenario.env_id, agent)),
    }
    cap = _STATE["max_steps"]
    if cap is not None:
        out["max_episode_steps"] = min(out.get("max_episode_steps", cap), cap)
    return out


def _run_job(job: tuple[int, int, int | None, int]) -> dict[str, Any]:
    """One episode's record; ``{"unplannable": message}`` (and the job) where the agent's
    controller cannot plan the episode's command."""
    a, s, level, index = job
    scenario: Scenario = _STATE["scenarios"][s]
    agent = _STATE["agents"][a]
    try:
        rec = run_episode(
            agent,
            scenario.env_id,
            episode_overrides(scenario, level, index, agent),
            episode_seed(_STATE["seed"], index),
            robot=_STATE["robot"],
        )
    except UnplannableCommand as exc:
        rec = {"unplannable": str(exc)}
    return {**rec, "agent": a, "scenario": s, "level": level, "index": index}


def _run_group(jobs: list[tuple[int, int, int | None, int]]) -> list[dict[str, Any]]:
    """:func:`_run_job` of jobs of one agent, scenario and level, as one batch of robots."""
    a, s, level, _ = jobs[0]
    scenario: Scenario = _STATE["scenarios"][s]
    agent = _STATE["agents"][a]
    try:
        records = run_episodes(
            agent,
            scenario.env_id,
            [episode_overrides(scenario, level, index, agent) for *_, index in jobs],
            [episode_seed(_STATE["seed"], index) for *_, index in jobs],
            robot=_STATE["robot"],
        )
    except UnplannableCommand as exc:  # one robot's command is enough: the agent's scenario
        records = [{"unplannable": str(exc)}] * len(jobs)
    return [
        {**rec, "agent": a, "scenario": s, "level": level, "index": index}
        for rec, (*_, index) in zip(records, jobs, strict=True)
    ]


def _groups(jobs: list, batch: int) -> list[list]:
    """``jobs`` in groups of at most ``batch`` of one agent, scenario and level (in order)."""
    by_key: dict[tuple, list] = {}
    for job in jobs:
        by_key.setdefault(job[:3], []).append(job)
    return [g[k : k + batch] for g in by_key.values() for k in range(0, len(g), batch)]


class _Progress:
    """``episodes done / total``, elapsed and ETA on stderr, at most every ``every_s`` (the
    total grows while push sweeps are extended)."""

    def __init__(self, enabled: bool, every_s: float = 5.0) -> None:
        self.total, self.enabled, self.every_s = 0, enabled, every_s
        self.done, self.t0, self.last = 0, time.perf_counter(), -float("inf")

    def step(self) -> None:
        self.done += 1
        now = time.perf_counter()
        if not self.enabled or (now - self.last < self.every_s and self.done < self.total):
            return
        self.last = now
        elapsed = now - self.t0
        eta = elapsed / self.done * (self.total - self.done)
        print(
            f"evaluate: {self.done}/{self.total} episodes, {elapsed:.0f} s, ETA {eta:.0f} s",
            file=sys.stderr,
            flush=True,
        )


@contextlib.contextmanager
def _executor(workers: int, progress: _Progress, ray: str | None = None, batch: int = 1):
    """A function running a list of jobs into records (in job order for Ray, else in the
    order they finish): in this process, in ``workers`` forked processes, or as Ray tasks
    (``ray``: an address, or ``"local"``; one episode each); its ``info`` is the report's
    ``executor``. ``batch`` > 1: up to that many episodes at once (:func:`_run_group`)."""
    if ray is not None:
        from agents.evaluation.ray_executor import ray_jobs

        with ray_jobs(_STATE, ray, workers, progress) as run:
            yield run
        return
    import multiprocessing

    import torch

    def runner(mapper, info: dict[str, Any]):
        def run(jobs: list) -> list[dict[str, Any]]:
            progress.total += len(jobs)
            out = []
            if batch > 1:
                for recs in mapper(_run_group, _groups(jobs, batch)):
                    for rec in recs:
                        out.append(rec)
                        progress.step()
                return out
            for rec in mapper(_run_job, jobs):
                out.append(rec)
                progress.step()
            return out

        run.info = {**info, "batch": batch}
        return run

    if workers <= 1:
        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as in the workers: the same floating-point results
        clear_cache()
        try:
            yield runner(map, {"kind": "sequential", "workers": 1})
        finally:
            torch.set_num_threads(threads)
        return
    with multiprocessing.get_context("fork").Pool(workers, initializer=init_worker) as pool:
        yield runner(
            lambda f, jobs: pool.imap_unordered(f, jobs, chunksize=1),
            {"kind": "pool", "workers": workers},
        )


#: episodes run at once by default (robots of one vector env; see :func:`evaluate`)
DEFAULT_BATCH = 16

#: levels the push benchmark runs first (2–8 N·s with the default step), then one or two more
#: per round for each agent until :func:`sweep_done`
_FIRST_LEVELS = 4


def _next_levels(
    records: list[dict[str, Any]], a: int, s: int, scenario: Scenario, episodes: int
) -> list[int]:
    """The levels to run next in agent ``a``'s sweep of scenario ``s`` ([] when it is done, or
    not plannable for the agent)."""
    survival, pushed = [], False
    for li in range(len(scenario.levels)):
        eps = [r for r in records if r["agent"] == a and r["scenario"] == s and r["level"] == li]
        if not eps:
            break
        if any("unplannable" in r for r in eps):
            return []
        survival.append(sum(r["survived"] for r in eps) / episodes)
        pushed = pushed or any(r["push_delivered_Ns"] > 0 for r in eps)
    if sweep_done(survival) or len(survival) == len(scenario.levels) or not pushed:
        return []  # (no push delivered: a max_episode_steps cap ends the episodes before it)
    more = 2 if survival and survival[-1] > 0.5 else 1  # far from 0: two at a time
    return list(range(len(survival), min(len(survival) + more, len(scenario.levels))))


def _skip_reason(scenario: Scenario) -> str | None:
    """Why an optional scenario cannot run here (None: it can; a command plan-only's controller
    cannot plan is not a reason: that is per agent, see :func:`_not_plannable`)."""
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
    except UnplannableCommand:
        return None
    except (NotImplementedError, ValueError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def _not_plannable(records: list[dict[str, Any]]) -> dict[tuple[int, int], str]:
    """``{(agent, scenario): the env's message}`` of the agents' scenarios with an episode whose
    command the agent's controller could not plan (the first such episode's message)."""
    out: dict[tuple[int, int], str] = {}
    for r in sorted(
        records, key=lambda r: (r["level"] if r["level"] is not None else -1, r["index"])
    ):
        if "unplannable" in r:
            out.setdefault((r["agent"], r["scenario"]), r["unplannable"])
    return out


def mismatches(agent: AgentSpec, scenarios: list[Scenario]) -> list[dict[str, Any]]:
    """The agent's training config vs each scenario's, grouped: ``[{field, trained, evaluated,
    scenarios}]``; fields a scenario (or ``max_episode_steps``) sets are not compared, nor the
    scenarios whose command the agent cannot plan."""
    if agent.env_config is None:
        return []
    grouped: dict[tuple, dict[str, Any]] = {}
    for sc in scenarios:
        own = sc.episode_overrides(0 if sc.levels else None, 0, agent_config(sc.env_id, agent))
        exempt = {dotted(k) for k in own}
        if _STATE["max_steps"] is not None:
            exempt.add("max_episode_steps")
        try:
            evaluated = config_of(episode_overrides(sc, 0, 0, agent), sc.env_id)
        except UnplannableCommand:
            continue
        diffs = config_diff(agent.env_config, config_as_json(evaluated), exempt)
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
    own_baseline: bool | None = None,
    progress: bool = False,
    push_episodes: int = PUSH_EPISODES,
    push_speed: float = PUSH_SPEED,
    push_level_step: float = PUSH_LEVEL_STEP,
    trust_pickle: bool = False,
    ray: str | None = None,
    batch: int = DEFAULT_BATCH,
) -> dict[str, Any]:
    """Run the evaluation; the report (the JSON layout).

    Args:
        checkpoints: run directories or model zips; plan-only always runs beside them.
        suite: a suite name, ``"all"``, or a comma list (:data:`SUITES`).
        episodes: per scenario (per push level), >= 1.
        seed: the base seed of the episodes' env seeds.
        workers: processes (fork), >= 1; with ``ray="local"`` the CPUs of the Ray instance
            started here.
        env_kwargs: env options for every agent (reported where they differ from a
            checkpoint's training config).
        max_episode_steps: caps every scenario's episode length (quick checks).
        own_baseline: also run plan-only on each checkpoint's own controller; None: when a
            checkpoint acts on another controller than the shared one
            (:func:`agents.evaluation.priors.baseline_agents`).
        progress: print episodes done / total and the ETA to stderr while it runs.
        push_episodes: the push benchmark's episodes (draws) per level, >= 1.
        push_speed: the forward command of the push suites (m/s).
        push_level_step: the push benchmark's level spacing (N·s).
        trust_pickle: load pickle-based checkpoints of runs this machine did not write (a
            checkpoint's safe files never need it).
        ray: run every episode as a Ray task (:mod:`agents.evaluation.ray_executor`):
            ``"local"`` on a Ray instance started here, or a cluster's address (``auto``,
            ``HOST:PORT``, ``ray://HOST:PORT``); None: this process or the fork pool.
        batch: the most episodes (of one agent, scenario and level) run at once, as the robots
            of one batched vector env, >= 1 (1: one env per episode; the records are the same;
            Ray runs one episode per task).
    """
    for name, value in (
        ("episodes", episodes),
        ("workers", workers),
        ("push_episodes", push_episodes),
        ("batch", batch),
    ):
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
    t0 = time.perf_counter()
    robot = load_model(G1)
    _STATE.update(
        robot=robot, seed=int(seed), env_kwargs=dict(env_kwargs or {}), max_steps=max_episode_steps
    )
    base = config_of(_STATE["env_kwargs"])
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
            push_episodes=push_episodes,
            seed=int(seed),
            push_speed=push_speed,
            push_level_step=push_level_step,
        )
    ]
    _STATE["scenarios"] = scenarios
    loaded, interfaces = load_checkpoints(
        checkpoints, robot, _STATE["env_kwargs"], trust_pickle=trust_pickle
    )
    agents = unique_names(baseline_agents(interfaces, _STATE["env_kwargs"], own_baseline) + loaded)
    _STATE["agents"] = agents
    skipped = {}
    for sc in scenarios:
        reason = _skip_reason(sc) if sc.optional else None
        if reason:
            skipped[sc.name] = reason
    live = [i for i, sc in enumerate(scenarios) if sc.name not in skipped]

    def n_episodes(s: int) -> int:
        return len(scenarios[s].draws) if scenarios[s].swept else episodes

    jobs = [
        (a, s, level, i)
        for s in live
        for a in range(len(agents))
        for level in (
            range(min(_FIRST_LEVELS, len(scenarios[s].levels)))
            if scenarios[s].swept
            else range(len(scenarios[s].levels))
            if scenarios[s].levels
            else [None]
        )
        for i in range(n_episodes(s))
    ]
    with _executor(workers, _Progress(progress), ray, batch) as run:
        records = run(jobs)
        while jobs:  # extend each push benchmark sweep until survival is 0 twice running
            jobs = [
                (a, s, level, i)
                for s in live
                if scenarios[s].swept
                for a in range(len(agents))
                for level in _next_levels(records, a, s, scenarios[s], n_episodes(s))
                for i in range(n_episodes(s))
            ]
            records += run(jobs)
    executor = run.info
    unplannable = _not_plannable(records)
    results = []
    for s in live:
        sc = scenarios[s]
        for a, agent in enumerate(agents):
            if (a, s) in unplannable:
                continue
            eps = [r for r in records if r["agent"] == a and r["scenario"] == s]
            pool = {} if sc.pool is None else {"pool": sc.pool}
            results.append({"agent": agent.name, "scenario": sc.name, **pool, **aggregate(eps, sc)})
    report = {
        "results": results,
        "suite": suite,
        "seed": int(seed),
        "episodes_per_scenario": episodes,
        "push_episodes": push_episodes,
        "push_speed_mps": push_speed,
        "episode_seeds": [episode_seed(seed, i) for i in range(episodes)],
        "workers": workers,
        "executor": executor,
        "env_kwargs": _STATE["env_kwargs"],
        "max_episode_steps": max_episode_steps,
        "agents": [{**a.describe(), "interface": agent_interface(a)} for a in agents],
        "config_mismatches": {
            agent.name: mismatches(agent, [scenarios[s] for s in live if (a, s) not in unplannable])
            for a, agent in enumerate(agents)
            if agent.path
        },
        "scenarios": [sc.describe() for sc in scenarios],
        "skipped": [{"scenario": k, "reason": v} for k, v in skipped.items()],
        "not_plannable": [
            {"agent": agents[a].name, "scenario": scenarios[s].name, "reason": reason}
            for (a, s), reason in sorted(unplannable.items(), key=lambda kv: (kv[0][1], kv[0][0]))
        ],
        "versions": versions(),
        "wall_s": time.perf_counter() - t0,
    }
    report["pooled"] = pooled_results(report)
    report["vs_plan_only"] = vs_plan_only(report)
    report["push_vs_plan_only"] = push_comparisons(report)
    return report


def write_videos(report: dict[str, Any], out: str | Path, fps: int = 25) -> list[Path]:
    """One episode (episode 0; the middle impulse level of a push sweep) per agent and scenario
    of the last :func:`evaluate` run, rendered in ``rgb_array`` mode at ``fps`` (every
    50/fps-th env step), as mp4."""
    import imageio.v3 as iio

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    by_name = {sc.name: sc for sc in _STATE["scenarios"]}
    done = {(r["agent"], r["scenario"]) for r in report["results"]}
    for sc in by_name.values():
        level = len(sc.levels) // 2 if sc.levels else None
        for agent in (a for a in _STATE["agents"] if (a.name, sc.name) in done):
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
