"""One push of the evaluation's push suite, traced step by step for plan-only and checkpoints.

    python -m agents.tools.push_trace [CHECKPOINT ...] [--direction left|right|forward|backward]
        [--impulse 8] [--episode 0] [--seed 0] [--out push_trace.png] [--json trace.json]

The episode is the push suite's (:mod:`agents.evaluation.scenarios`: 0.25 m/s forward, one 0.1 s
push at the pelvis 30 % into the 4th step's single support, the episode ends 3 s after it), with the
impulse and direction given here and the env seed of episode ``--episode`` of ``--seed``; every
agent runs it from the same seed, each through the control interface it was trained with. The
figure shows, per agent, the top view (CoM, measured DCM ``x + ẋ/ω``, where each foot landed)
and the DCM error to the plan along the push (heading frame) against time: where a fall starts,
and whether the footsteps moved.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from agents.cli import add_trust_pickle, env_kwargs_from_args
from agents.evaluation import (
    EVAL_ENV,
    AgentSpec,
    agent_interface,
    baseline_agents,
    clear_cache,
    episode_seed,
    load_checkpoints,
    run_episode,
    unique_names,
)
from agents.evaluation.priors import config_of, with_shared
from agents.evaluation.scenarios import PUSH_DIRECTIONS, push_scenario

__all__ = ["AIRBORNE_S", "DIRECTIONS", "plot_traces", "trace_push"]

#: a foot counts as landed when it carries load after at least this long unloaded (s): shorter
#: unloaded spells are a stance foot's heel or toe chattering, not a step
AIRBORNE_S = 0.1

#: push direction → (push scenario, angle in the heading frame (rad)), from the push suite
DIRECTIONS = {
    label: (scenario, angle)
    for scenario, directions in PUSH_DIRECTIONS.items()
    for label, angle in directions
}


def _scenario_overrides(
    direction: str, impulse: float, robot, interface: dict[str, Any]
) -> dict[str, Any]:
    if direction not in DIRECTIONS:
        raise ValueError(f"direction must be one of {sorted(DIRECTIONS)}, got {direction!r}")
    if not (math.isfinite(impulse) and 0.0 <= impulse <= 100.0):
        raise ValueError(f"impulse must be in [0, 100] N·s, got {impulse}")
    name, angle = DIRECTIONS[direction]
    own = config_of(interface)  # its gait times the push
    scenario = push_scenario(name, own, robot)
    return {
        **scenario.episode_overrides(None, 0, own),
        "push_impulse_range": (impulse, impulse),
        "push_angle_range": (angle, angle),
    }


def _registered_kwargs() -> dict[str, Any]:
    import gymnasium as gym

    return dict(gym.spec(EVAL_ENV).kwargs or {})


def trace_push(
    agent: AgentSpec,
    direction: str = "left",
    impulse: float = 8.0,
    episode: int = 0,
    seed: int = 0,
    robot=None,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run the push episode for ``agent`` (with the env options ``env_kwargs`` every agent
    gets on top of its own interface, as ``evaluate.py --env-kwargs``) and record it.

    Returns a dict of lists: ``t`` (s, plan time), ``com`` and ``dcm`` (m, world, (n, 2)),
    ``dcm_error`` (m, heading frame: along the push direction and across it, (n, 2)),
    ``landings`` (``[t, foot, x, y]`` where a foot touched down), ``action`` (the clipped action
    applied at each step, in the agent's own interface: 12 joint, 4 plan or 16 hybrid entries,
    zeros for plan-only), ``push`` (start, end (s), force (N, world)), ``termination`` (None:
    survived) and ``steps``.
    """
    from lipgym.robots import G1, load_model

    robot = load_model(G1) if robot is None else robot
    interface = with_shared(agent_interface(agent), env_kwargs)
    overrides = {**interface, **_scenario_overrides(direction, impulse, robot, interface)}
    push_angle = DIRECTIONS[direction][1]
    keys = ("t", "com", "dcm", "dcm_error", "landings", "action")
    out: dict[str, Any] = {k: [] for k in keys}
    airborne = [0.0, 0.0]  # s each foot has been unloaded
    pushes: list = []

    def record(env, action: np.ndarray, info: dict[str, Any]) -> None:
        u = env.unwrapped
        pushes[:] = u.pushes.history
        if "com" not in info:  # an unstable step measures nothing
            return
        om = u.controller.planner.config.omega  # the planner exists from the first reset
        ref, contacts, com3, vel3 = u.controller.observe(u.data)
        t = float(info["time"])
        dcm = com3[:2] + vel3[:2] / om
        a = ref.pelvis_yaw + push_angle  # the push direction, world frame
        err = dcm - ref.dcm
        out["t"].append(t)
        out["com"].append(com3[:2].tolist())
        out["dcm"].append(dcm.tolist())
        out["dcm_error"].append(
            [
                math.cos(a) * err[0] + math.sin(a) * err[1],  # along the push
                -math.sin(a) * err[0] + math.cos(a) * err[1],  # across it
            ]
        )
        out["action"].append(action.tolist())
        for foot in (0, 1):  # a touchdown: loaded after >= AIRBORNE_S in the air
            if not contacts.loaded[foot]:
                airborne[foot] += u.config.control_dt
                continue
            if airborne[foot] >= AIRBORNE_S:
                x_, y_ = contacts.sole_centre[foot, :2].tolist()
                out["landings"].append([t, foot, x_, y_])
            airborne[foot] = 0.0

    result = run_episode(
        agent, EVAL_ENV, overrides, episode_seed(seed, episode), robot, on_step=record
    )
    out["push"] = (
        [pushes[0].t_start, pushes[0].t_start + pushes[0].duration, pushes[0].force.tolist()]
        if pushes
        else None
    )
    out["termination"] = result["termination"]
    out["steps"] = len(out["t"])
    out["direction"], out["impulse_Ns"] = direction, float(impulse)
    return out


def plot_traces(traces: dict[str, dict[str, Any]], out: str | Path) -> Path:
    """Top view and DCM error of each agent's trace (one row per agent), saved as PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(traces)
    fig, axes = plt.subplots(n, 2, figsize=(11, 3.4 * n), squeeze=False)
    for row, (name, tr) in zip(axes, traces.items(), strict=True):
        top, err = row
        com, dcm = np.array(tr["com"]), np.array(tr["dcm"])
        t = np.array(tr["t"])
        fate = "survived" if tr["termination"] is None else f"fell ({tr['termination']})"
        if com.size:
            top.plot(com[:, 0], com[:, 1], "C0", lw=1.2, label="CoM")
            top.plot(dcm[:, 0], dcm[:, 1], "C1", lw=0.8, alpha=0.8, label="DCM x + ẋ/ω")
        for _, foot, x, y in tr["landings"]:
            top.plot(x, y, "s", ms=6, mfc="none", color="C2" if foot == 0 else "C3")
        top.plot([], [], "s", mfc="none", color="C2", label="left foot landed")
        top.plot([], [], "s", mfc="none", color="C3", label="right foot landed")
        if tr["push"] is not None and com.size:
            t0, _, force = tr["push"]
            k = int(np.searchsorted(t, t0))
            k = min(k, len(com) - 1)
            f = np.array(force)
            top.annotate(
                "",
                xy=com[k] + 0.12 * f / np.linalg.norm(f),
                xytext=com[k],
                arrowprops={"arrowstyle": "->", "color": "k"},
            )
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("x (m)")
        top.set_ylabel("y (m)")
        top.set_title(f"{name}: {tr['direction']} {tr['impulse_Ns']:g} N·s, {fate}", fontsize=9)
        e = np.array(tr["dcm_error"])
        if e.size:
            err.plot(t, 100 * e[:, 0], "C1", label="along the push")
            err.plot(t, 100 * e[:, 1], "C4", lw=0.8, label="across")
        if tr["push"] is not None:
            err.axvspan(tr["push"][0], tr["push"][1], color="0.8", label="push")
        for t_land, foot, *_ in tr["landings"]:
            err.axvline(t_land, color="C2" if foot == 0 else "C3", lw=0.6, alpha=0.6)
        err.axhline(0.0, color="k", lw=0.5)
        err.set_xlabel("time (s; vertical lines: touchdowns)")
        err.set_ylabel("DCM − plan (cm)")
    for ax in axes[-1]:  # one legend per column, below the last row: no curve covered
        ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.22), ncol=3)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> dict[str, dict[str, Any]]:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("checkpoints", nargs="*", help="run directories or model zips")
    p.add_argument("--direction", default="left", choices=sorted(DIRECTIONS))
    p.add_argument("--impulse", type=float, default=8.0, help="N·s")
    p.add_argument("--episode", type=int, default=0, help="episode index (sets the env seed)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default="push_trace.png")
    p.add_argument("--json", default=None, help="write the traces here")
    p.add_argument(
        "--env-kwargs",
        nargs="*",
        default=None,
        help="env options for every agent (key=value, e.g. controller=classic)",
    )
    add_trust_pickle(p)
    args = p.parse_args(argv)
    env_kwargs = env_kwargs_from_args(p, args.env_kwargs, _registered_kwargs())
    from lipgym.robots import G1, load_model

    robot = load_model(G1)
    clear_cache()
    loaded, interfaces = load_checkpoints(
        args.checkpoints, robot, env_kwargs, trust_pickle=args.trust_pickle
    )
    agents = unique_names(baseline_agents(interfaces, env_kwargs) + loaded)
    traces = {
        a.name: trace_push(
            a, args.direction, args.impulse, args.episode, args.seed, robot, env_kwargs
        )
        for a in agents
    }
    for name, tr in traces.items():
        fate = "survived" if tr["termination"] is None else f"fell: {tr['termination']}"
        print(f"{name}: {fate} after {tr['steps']} steps, {len(tr['landings'])} touchdowns")
    print(f"wrote {plot_traces(traces, args.out)}")
    if args.json:
        Path(args.json).write_text(json.dumps(traces, indent=1))
    return traces


if __name__ == "__main__":
    main()
