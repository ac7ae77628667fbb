"""A quick push screen: survival per direction at a few impulses, on the push suite's episodes.

    python -m agents.tools.push_screen [CHECKPOINT ...] [--scenario push-sagittal|push-lateral]
        [--levels 15,20] [--episodes 8] [--seed 0] [--push-step 4] [--workers 2]
        [--no-plan-only] [--env-kwargs JSON|k=v ...]

For trying controller settings (plan-only with ``--env-kwargs``) or checkpoints near the fall
boundary in seconds rather than the push suite's minutes. Episode ``i`` of a level is the push
suite's (:mod:`agents.evaluation.scenarios`: 0.25 m/s forward, one 0.1 s push at the pelvis
30 % into the pushed step's single support, the episode ends 3 s after the push): the env seed
``episode_seed(seed, i)`` and the direction ``i mod 2``, so the screen's episodes are the
suite's first ones at each level. Checkpoints act through the interface and controller they
were trained with (``--env-kwargs`` on top), and plan-only runs beside them, also on a
checkpoint's own controller where that differs, as in ``evaluate.py``.

A screen, not a measurement: with a few episodes per direction a level's survival moves in
large steps, and near the fall boundary single episodes flip with the initial noise; quote
``evaluate.py --suite push`` (20 episodes per level) for numbers.
"""

from __future__ import annotations

import argparse
import math
from concurrent.futures import ProcessPoolExecutor
from typing import Any

import gymnasium as gym

from agents.cli import add_env_kwargs, add_trust_pickle, bounded_int, env_kwargs_from_args
from agents.evaluation import (
    EVAL_ENV,
    AgentSpec,
    agent_interface,
    baseline_agents,
    episode_seed,
    init_worker,
    load_checkpoints,
    run_episode,
    unique_names,
)
from agents.evaluation.priors import config_of, with_shared
from agents.evaluation.scenarios import PUSH_DIRECTIONS, PUSH_STEP, push_scenario

__all__ = ["format_screen", "screen"]

_WORKER: dict[str, Any] = {}


def _scenario(env_kwargs: dict[str, Any], name: str, push_step: int | None, robot):
    return push_scenario(name, config_of(env_kwargs), robot, push_step)


def _episode(job: tuple[AgentSpec, dict[str, Any], str, int, float, int, int]) -> bool:
    agent, env_kwargs, name, push_step, impulse, index, seed = job
    if "robot" not in _WORKER:
        from lipgym.robots import G1, load_model

        _WORKER["robot"] = load_model(G1)
    robot = _WORKER["robot"]
    scenario = _scenario(env_kwargs, name, push_step, robot)
    _, angle = scenario.directions[index % len(scenario.directions)]
    interface = with_shared(agent_interface(agent), env_kwargs)
    overrides = {
        **interface,
        # the push timed in the agent's own gait
        **scenario.episode_overrides(None, index, config_of(interface)),
        "push_impulse_range": (impulse, impulse),
        "push_angle_range": (angle, angle),
    }
    result = run_episode(agent, EVAL_ENV, overrides, episode_seed(seed, index), robot)
    return bool(result["survived"])


def screen(
    checkpoints: list[str] | None = None,
    scenario: str = "push-sagittal",
    levels: tuple[float, ...] = (15.0, 20.0),
    episodes: int = 8,
    seed: int = 0,
    push_step: int | None = None,
    workers: int = 1,
    env_kwargs: dict[str, Any] | None = None,
    plan_only: bool = True,
    trust_pickle: bool = False,
) -> list[dict[str, Any]]:
    """Survival of each agent at each impulse (N·s), per push direction.

    Returns one row per (agent, level): ``agent``, ``impulse_Ns`` and ``survived`` /
    ``episodes`` per direction label (``{"forward": [3, 4], ...}``).
    """
    if scenario not in PUSH_DIRECTIONS:
        raise ValueError(f"scenario must be one of {sorted(PUSH_DIRECTIONS)}, got {scenario!r}")
    if isinstance(episodes, bool) or not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes must be an integer >= 1, got {episodes}")
    if not levels or not all(math.isfinite(j) and 0.0 <= j <= 100.0 for j in levels):
        raise ValueError(f"levels must be impulses in [0, 100] N·s, got {levels}")
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers must be an integer >= 1, got {workers}")
    env_kwargs = dict(env_kwargs or {})
    from lipgym.robots import G1, load_model

    robot = load_model(G1)
    _scenario(env_kwargs, scenario, push_step, robot)  # bad settings fail here, not in a worker
    loaded, interfaces = load_checkpoints(checkpoints or [], robot, env_kwargs, trust_pickle)
    agents = unique_names((baseline_agents(interfaces, env_kwargs) if plan_only else []) + loaded)
    if not agents:
        raise ValueError("nothing to screen: give checkpoints or leave plan-only on")
    jobs = [
        (agent, env_kwargs, scenario, push_step, float(j), i, seed)
        for agent in agents
        for j in levels
        for i in range(episodes)
    ]
    if workers == 1:
        _WORKER["robot"] = robot
        outcomes = list(map(_episode, jobs))
    else:
        with ProcessPoolExecutor(workers, initializer=init_worker) as pool:
            outcomes = list(pool.map(_episode, jobs))
    labels = [label for label, _ in PUSH_DIRECTIONS[scenario]]
    rows, k = [], 0
    for agent in agents:
        for j in levels:
            counts = {label: [0, 0] for label in labels}
            for i in range(episodes):
                c = counts[labels[i % len(labels)]]
                c[0] += int(outcomes[k])
                c[1] += 1
                k += 1
            rows.append({"agent": agent.name, "impulse_Ns": float(j), **counts})
    return rows


def format_screen(rows: list[dict[str, Any]]) -> str:
    """The rows as a Markdown table: survived / episodes per direction."""
    if not rows:
        return ""
    labels = [k for k in rows[0] if k not in ("agent", "impulse_Ns")]
    lines = [
        "| agent | impulse N·s | " + " | ".join(labels) + " |",
        "| --- | ---: | " + " | ".join("---:" for _ in labels) + " |",
    ]
    for r in rows:
        cells = [f"{r[label][0]}/{r[label][1]}" for label in labels]
        lines.append(f"| {r['agent']} | {r['impulse_Ns']:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> list[dict[str, Any]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("checkpoints", nargs="*", help="run directories or model zips")
    p.add_argument("--scenario", default="push-sagittal", choices=sorted(PUSH_DIRECTIONS))
    p.add_argument("--levels", default="15,20", help="impulses (N·s), comma-separated")
    p.add_argument(
        "--episodes",
        type=bounded_int(1, 10_000, "episodes per level"),
        default=8,
        help="per level, directions alternating",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--push-step",
        type=int,
        default=None,
        help=f"the pushed step (1 = first; default: the first from {PUSH_STEP} that leaves one "
        "push per episode)",
    )
    p.add_argument("--workers", type=bounded_int(1, 256, "worker processes"), default=1)
    p.add_argument("--no-plan-only", action="store_true", help="no baselines")
    add_trust_pickle(p)
    add_env_kwargs(p)
    args = p.parse_args(argv)
    try:
        levels = tuple(float(x) for x in args.levels.split(","))
    except ValueError:
        p.error(f"--levels must be comma-separated numbers (N·s), got {args.levels!r}")
    try:
        rows = screen(
            args.checkpoints,
            scenario=args.scenario,
            levels=levels,
            episodes=args.episodes,
            seed=args.seed,
            push_step=args.push_step,
            workers=args.workers,
            env_kwargs=env_kwargs_from_args(p, args.env_kwargs, gym.spec(EVAL_ENV).kwargs),
            plan_only=not args.no_plan_only,
            trust_pickle=args.trust_pickle,
        )
    except ValueError as e:
        p.error(str(e))
    print(format_screen(rows))
    return rows


if __name__ == "__main__":
    main()
