"""Benchmark of the Gymnasium environments: zero-action survival and environment steps per second.

    python benchmarks/bench_env.py [--seeds 20] [--steps 1000] [--id lipgym/G1Walk-v0]
        [--random] [--json out.json] [KEY=VALUE ...]
    python benchmarks/bench_env.py --speed [--speed-steps 2000]

``--speed`` measures, side by side in one run: env steps/s with a zero action in one process;
the raw physics bound (the same model's ``mj_step`` × substeps per env step, while walking);
Gymnasium's ``Humanoid-v5``; and a ``SubprocVecEnv`` of 2 (total steps/s and its ratio to one).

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


def _zero_steps_per_s(env, steps: int) -> float:
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=0)
    for _ in range(50):  # past the start transfer, walking
        env.step(zero)
    tic = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(zero)
        if term or trunc:
            env.reset(seed=1)
    return steps / (time.perf_counter() - tic)


def speed(steps: int = 2000) -> dict:
    """The side-by-side throughput table (see the module docstring)."""
    import mujoco
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    env = gym.make("lipgym/G1Walk-v0", max_episode_steps=10**9)
    one = _zero_steps_per_s(env, steps)
    inner = env.unwrapped
    model, data = inner.model, inner.data
    n_sub = inner.n_ticks * inner.controller.substeps
    tic = time.perf_counter()
    for _ in range(steps * n_sub // 4):
        mujoco.mj_step(model, data)  # the walking state, controls held
    raw = (steps // 4) / (time.perf_counter() - tic)
    env.close()
    hum = gym.make("Humanoid-v5")
    hum.reset(seed=0)
    tic = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = hum.step(hum.action_space.sample())
        if term or trunc:
            hum.reset()
    humanoid = steps / (time.perf_counter() - tic)
    hum.close()
    venv = make_vec_env(
        "lipgym/G1Walk-v0",
        n_envs=2,
        seed=0,
        vec_env_cls=SubprocVecEnv,
        vec_env_kwargs={"start_method": "fork"},
    )
    venv.reset()
    zero = np.zeros((2, *venv.action_space.shape), dtype=np.float32)
    for _ in range(50):
        venv.step(zero)
    tic = time.perf_counter()
    for _ in range(steps // 2):
        venv.step(zero)
    two = steps / (time.perf_counter() - tic)
    venv.close()
    rows = [
        ("lipgym/G1Walk-v0, zero action, 1 process", one, "must >= 600, target >= 1200"),
        (f"raw physics bound ({n_sub} mj_step per env step)", raw, ""),
        ("  env / raw physics", one / raw, "target >= 0.6"),
        ("gymnasium Humanoid-v5 (random actions)", humanoid, ""),
        ("SubprocVecEnv of 2, total", two, ""),
        ("  2 workers / 1 process", two / one, "must >= 1.7"),
    ]
    print(f"{'':<52}{'value':>10}")
    for name, value, target in rows:
        print(f"{name:<52}{value:>10.2f}  {target}")
    ok_must = one >= 600 and two / one >= 1.7
    ok_target = one >= 1200 and one / raw >= 0.6
    print(f"must: {'ok' if ok_must else 'MISSED'}   target: {'ok' if ok_target else 'MISSED'}")
    return {"rows": [{"name": n, "value": v, "target": t} for n, v, t in rows]}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--id", default="lipgym/G1Walk-v0")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--random", action="store_true", help="uniform random actions, not zero")
    p.add_argument("--json", help="write the rows and the summary here")
    p.add_argument("--speed", action="store_true", help="the side-by-side throughput table")
    p.add_argument("--speed-steps", type=int, default=2000)
    p.add_argument("overrides", nargs="*", help="gym.make overrides KEY=VALUE")
    args = p.parse_args(argv)
    if args.speed:
        res = speed(args.speed_steps)
        if args.json:
            with open(args.json, "w") as fh:
                json.dump(res, fh, indent=2)
        return res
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
