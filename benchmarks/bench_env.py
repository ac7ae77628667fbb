"""Benchmark of the Gymnasium environments: zero-action survival and environment steps per second.

    python benchmarks/bench_env.py [--seeds 20] [--steps 1000] [--id lipgym/G1Walk-v0]
        [--random] [--json out.json] [KEY=VALUE ...]
    python benchmarks/bench_env.py --speed [--speed-steps 2000] [--rounds 3]

``--speed`` measures, side by side in one run: env steps/s with a zero action in one process;
the same with ``action="hybrid"`` and exploring actions (N(0, 0.14): the footstep offset moves,
and the plan is rebuilt, every step); the raw physics bound (the same model's ``mj_step`` ×
substeps per env step, while walking); Gymnasium's ``Humanoid-v5``; two independent processes
at once (what the vCPUs scale to, no IPC); SB3's ``SubprocVecEnv`` of 2 and
``agents.training.vec_env.PinnedSubprocVecEnv`` of 2 (``train.py --vec-env subproc``: pinned
workers that poll before they sleep), totals and ratios to one process. Every env walks without
resets (one long episode), the vec envs included. The rounds are interleaved, so a slow spell of the
machine hits every row alike; the table shows medians.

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


UNBOUNDED = {"max_episode_steps": 10**9}  # the throughput runs never reset (one walk)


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


def _one_process(steps: int) -> float:
    env = gym.make("lipgym/G1Walk-v0", **UNBOUNDED)
    try:
        return _zero_steps_per_s(env, steps)
    finally:
        env.close()


def _hybrid_process(steps: int) -> float:
    """``action="hybrid"`` with PPO-like exploration (N(0, 0.14) per component): the footstep
    offset changes every step, so every step replans (resets after a fall)."""
    env = gym.make("lipgym/G1Walk-v0", action="hybrid", plan_step_scale=0.15, **UNBOUNDED)
    rng = np.random.default_rng(0)
    actions = np.clip(0.14 * rng.standard_normal((steps, 16)), -1, 1).astype(np.float32)
    try:
        _zero_steps_per_s(env, 0)
        tic = time.perf_counter()
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset(seed=1)
        return steps / (time.perf_counter() - tic)
    finally:
        env.close()


def _raw_physics(steps: int) -> tuple[float, int]:
    """The same model's ``mj_step`` alone, from a walking state with its controls held: env
    steps/s if an env step cost only its physics substeps."""
    import mujoco

    env = gym.make("lipgym/G1Walk-v0", **UNBOUNDED)
    _zero_steps_per_s(env, 0)
    inner = env.unwrapped
    model, data = inner.model, inner.data
    n_sub = inner.n_ticks * inner.controller.substeps
    n = max(steps // 4, 1)
    tic = time.perf_counter()
    for _ in range(n * n_sub):
        mujoco.mj_step(model, data)
    env.close()
    return n / (time.perf_counter() - tic), n_sub


def _humanoid(steps: int) -> float:
    hum = gym.make("Humanoid-v5")
    hum.reset(seed=0)
    hum.action_space.seed(0)
    tic = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = hum.step(hum.action_space.sample())
        if term or trunc:
            hum.reset()
    out = steps / (time.perf_counter() - tic)
    hum.close()
    return out


def _independent(steps: int) -> float:
    """Two processes stepping their own env at once, no IPC: what the vCPUs scale to."""
    import multiprocessing as mp

    with mp.get_context("fork").Pool(2) as pool:
        return float(sum(pool.map(_one_process, [steps, steps])))


def _vec(kind: str, steps: int) -> float:
    from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    from agents.training.vec_env import make_vec_env

    if kind == "sb3":
        venv = sb3_make_vec_env(
            "lipgym/G1Walk-v0",
            n_envs=2,
            seed=0,
            env_kwargs=UNBOUNDED,
            vec_env_cls=SubprocVecEnv,
            vec_env_kwargs={"start_method": "fork"},
        )
    else:
        venv = make_vec_env("lipgym/G1Walk-v0", 2, 0, env_kwargs=UNBOUNDED)
    try:
        venv.reset()
        zero = np.zeros((2, *venv.action_space.shape), dtype=np.float32)
        for _ in range(50):
            venv.step(zero)
        tic = time.perf_counter()
        for _ in range(steps // 2):
            venv.step(zero)
        return 2 * (steps // 2) / (time.perf_counter() - tic)
    finally:
        venv.close()


def speed(steps: int = 2000, rounds: int = 3) -> dict:
    """The side-by-side throughput table (see the module docstring): every measurement once per
    round, rounds interleaved; the table shows each row's median over the rounds and the
    ratios of the medians."""
    names = ("one", "hybrid", "raw", "humanoid", "independent", "sb3", "pinned")
    runs: dict[str, list[float]] = {k: [] for k in names}
    n_sub = 0
    for r in range(rounds):
        runs["one"].append(_one_process(steps))
        runs["hybrid"].append(_hybrid_process(steps))
        raw, n_sub = _raw_physics(steps)
        runs["raw"].append(raw)
        runs["humanoid"].append(_humanoid(steps))
        runs["independent"].append(_independent(steps))
        runs["sb3"].append(_vec("sb3", steps))
        runs["pinned"].append(_vec("pinned", steps))
        print(f"round {r + 1}/{rounds}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in runs.items()))
    med = {k: float(np.median(v)) for k, v in runs.items()}
    one = med["one"]
    rows = [
        ("lipgym/G1Walk-v0, zero action, 1 process", one, "must >= 600, target >= 1200"),
        ("  action=hybrid, exploring (a replan per step)", med["hybrid"], ""),
        (f"raw physics bound ({n_sub} mj_step per env step)", med["raw"], ""),
        ("  env / raw physics", one / med["raw"], "target >= 0.6"),
        ("gymnasium Humanoid-v5 (random actions)", med["humanoid"], ""),
        ("2 independent processes (no IPC), total", med["independent"], ""),
        ("  independent / 1 process (vCPU scaling)", med["independent"] / one, ""),
        ("SB3 SubprocVecEnv of 2, total", med["sb3"], ""),
        ("  SB3 SubprocVecEnv / 1 process", med["sb3"] / one, ""),
        ("PinnedSubprocVecEnv of 2, total", med["pinned"], ""),
        ("  2 workers / 1 process", med["pinned"] / one, "must >= 1.7"),
    ]
    print(f"\n{'median of ' + str(rounds) + ' rounds, env steps/s':<52}{'value':>10}")
    for name, value, target in rows:
        print(f"{name:<52}{value:>10.2f}  {target}")
    ok_must = one >= 600 and med["pinned"] / one >= 1.7
    ok_target = one >= 1200 and one / med["raw"] >= 0.6
    print(f"must: {'ok' if ok_must else 'MISSED'}   target: {'ok' if ok_target else 'MISSED'}")
    return {
        "rows": [{"name": n, "value": v, "target": t} for n, v, t in rows],
        "rounds": runs,
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--id", default="lipgym/G1Walk-v0")
    p.add_argument("--seeds", type=int, default=20)
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--random", action="store_true", help="uniform random actions, not zero")
    p.add_argument("--json", help="write the rows and the summary here")
    p.add_argument("--speed", action="store_true", help="the side-by-side throughput table")
    p.add_argument("--speed-steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=3, help="--speed: rounds (median shown)")
    p.add_argument("overrides", nargs="*", help="gym.make overrides KEY=VALUE")
    args = p.parse_args(argv)
    if args.speed:
        res = speed(args.speed_steps, args.rounds)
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
