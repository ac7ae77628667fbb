"""Benchmark of the Gymnasium environments: zero-action survival and environment steps per second.

    python benchmarks/bench_env.py [--seeds 20] [--steps 1000] [--id lipgym/G1Walk-v0]
        [--random] [--json out.json] [KEY=VALUE ...]

Each seed resets the environment (``reset(seed=s)``: the command is drawn from the config's
ranges) and steps it with a zero action (the plan-only controller) — or with uniform random
actions with ``--random`` — until it terminates or ``--steps`` steps have run. A seed survives
if it was not terminated. ``KEY=VALUE`` pairs are ``gym.make`` overrides (values parsed as JSON
when they parse, e.g. ``terrain='"rough"'`` or ``push=true``). The acceptance line is the
issue's: a zero action survives 1000 steps on ≥ 19/20 seeds of ``G1Walk-v0``.
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import lipgym  # noqa: F401  (registers the ids)


def _overrides(pairs: list[str]) -> dict:
    out = {}
    for pair in pairs:
        key, _, value = pair.partition("=")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value
    return out


def run(env_id: str, seeds: int, steps: int, random: bool, overrides: dict) -> dict:
    env = gym.make(env_id, **overrides)
    rows = []
    total_steps, total_time = 0, 0.0
    for seed in range(seeds):
        env.reset(seed=seed)
        env.action_space.seed(seed)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        termination, n = None, 0
        tic = time.perf_counter()
        for n in range(1, steps + 1):  # noqa: B007
            a = env.action_space.sample() if random else zero
            _, _, terminated, truncated, info = env.step(a)
            if terminated:
                termination = info["termination"]
                break
            if truncated:
                break
        total_time += time.perf_counter() - tic
        total_steps += n
        rows.append({"seed": seed, "steps": n, "termination": termination})
        print(f"seed {seed:3d}: {n:5d} steps  {termination or 'survived'}", flush=True)
    env.close()
    survived = sum(r["termination"] is None for r in rows)
    return {
        "id": env_id,
        "overrides": overrides,
        "action": "random" if random else "zero",
        "rows": rows,
        "survived": survived,
        "seeds": seeds,
        "steps_per_s": total_steps / total_time,
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--id", default="lipgym/G1Walk-v0")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--random", action="store_true", help="uniform random actions, not zero")
    p.add_argument("--json", help="write the rows and the summary here")
    p.add_argument("overrides", nargs="*", help="gym.make overrides KEY=VALUE")
    args = p.parse_args(argv)
    overrides = _overrides(args.overrides)
    overrides.setdefault("max_episode_steps", args.steps)
    res = run(args.id, args.seeds, args.steps, args.random, overrides)
    print(
        f"\n{res['id']} {overrides}, {res['action']} action: survived {res['survived']}/"
        f"{res['seeds']} x {args.steps} steps, {res['steps_per_s']:.0f} env steps/s"
    )
    plain = set(overrides) == {"max_episode_steps"}
    if args.id == "lipgym/G1Walk-v0" and plain and not args.random and args.steps >= 1000:
        ok = res["survived"] * 20 >= 19 * res["seeds"]
        verdict = "ok" if ok else "MISSED"
        print(f"acceptance: zero action survives 1000 steps on >= 19/20 seeds: {verdict}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return res


if __name__ == "__main__":
    main()
