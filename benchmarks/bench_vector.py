"""Throughput of the batched vector env against the physics bound, side by side in one run.

    python benchmarks/bench_vector.py [--sizes 1,4,16,64] [--steps 400] [--rounds 3]
        [--threads 2] [--json out.json]

Rows (env steps/s, all robots together; medians of interleaved rounds, so a slow spell of the
machine hits every row alike):

- ``single``: one ``gym.make("lipgym/G1Walk-v0")`` env, zero action, in one process;
- ``raw 1 thread`` / ``raw T threads``: the physics alone — 16 copies of a walking state, each
  stepped ``n_sub`` ``mj_step`` per env step with its controls held, on 1 and on T threads
  (the bound the batched env's physics runs into);
- ``replay 1 thread`` / ``replay T threads``: the physics alone of the walk itself — the 16
  robots of ``vector 16`` walk in one process while their controls (and push forces) of every
  tick are recorded, then fresh copies of their states are stepped through those controls on 1
  and on T threads. The replay ends on the env's own final states bit for bit (checked), so it
  is exactly the env's physics without its controller, observation and reward; held controls
  freeze a walking robot into a pose that is lighter to simulate (fewer solver iterations and
  contacts per ``mj_step``);
- ``vector N``: ``gym.make_vec(..., num_envs=N, vectorization_mode="vector_entry_point")``
  over T worker processes (its default on T CPUs), zero actions, and the memory it added (PSS
  of the main process and the workers, MiB); and N = 16 in one process with T physics threads
  (``num_workers=1``);
- ``pinned subproc 2``: train.py's former default, 2 pinned worker processes.

Each measurement runs in a fresh process (spawned), so memory and caches start alike. Every env
walks without resets (one long episode). The acceptance lines are the vector env issue's: at
N = 16 at least 2,000 env steps/s and at least 0.5 of the raw T-thread bound (target 0.75), and the
single env at least 0.5 of its 1-thread bound (target); each ratio is printed against both
bounds, the held-controls one and the replayed walk.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

ENV_ID = "lipgym/G1Walk-v0"
UNBOUNDED = {"max_episode_steps": 10**9}
WARMUP = 50


def _pss_mib(pid: int | str = "self") -> float:
    """Proportional set size of a process (MiB): its own pages plus its share of the pages it
    shares (forked workers share the parent's until they write them)."""
    with open(f"/proc/{pid}/smaps_rollup") as fh:
        for line in fh:
            if line.startswith("Pss:"):
                return int(line.split()[1]) / 1024
    return float("nan")


def _single(steps: int) -> dict:
    import gymnasium as gym

    import lipgym  # noqa: F401

    env = gym.make(ENV_ID, **UNBOUNDED)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=0)
    for _ in range(WARMUP):
        env.step(zero)
    tic = time.perf_counter()
    for _ in range(steps):
        env.step(zero)
    return {"steps_per_s": steps / (time.perf_counter() - tic)}


def _raw(steps: int, threads: int) -> dict:
    import gymnasium as gym
    import mujoco

    import lipgym  # noqa: F401

    env = gym.make(ENV_ID, **UNBOUNDED)
    zero = np.zeros(env.action_space.shape, dtype=np.float32)
    env.reset(seed=0)
    for _ in range(WARMUP):
        env.step(zero)
    inner = env.unwrapped
    model = inner.model
    n_sub = inner.n_ticks * inner.controller.substeps
    datas = []
    for _ in range(16):
        d = mujoco.MjData(model)
        mujoco.mj_copyData(d, model, inner.data)
        datas.append(d)
    groups = [datas[i::threads] for i in range(threads)]

    def run(group: list, reps: int) -> None:
        for _ in range(reps):
            for d in group:
                mujoco.mj_step(model, d, n_sub)

    reps = max(steps // 16, 1)
    tic = time.perf_counter()
    if threads == 1:
        run(datas, reps)
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, groups, [reps] * threads))
    return {"steps_per_s": 16 * reps / (time.perf_counter() - tic), "n_sub": n_sub}


@dataclass
class WalkRecord:
    """A walk of N robots recorded for its physics alone (:func:`record_walk`): each robot's
    model, its state before the first recorded tick, the controls (nu,) and pelvis push forces
    (per substep, world x, y in N) of every tick, and its final ``qpos``."""

    models: list
    starts: list
    ticks: list[list[tuple[np.ndarray, list]]]
    finals: list[np.ndarray]
    pelvis: int
    steps: int


def record_walk(steps: int, n: int = 16, env_id: str = ENV_ID) -> WalkRecord:
    """Walk ``n`` robots of ``env_id`` in one process (zero actions, seed 0, after the warm-up)
    for ``steps`` env steps, recording what each tick hands to the physics."""
    import gymnasium as gym
    import mujoco

    import lipgym  # noqa: F401

    venv = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_workers=1,
        num_threads=1,
        **UNBOUNDED,
    )
    zero = np.zeros(venv.action_space.shape, dtype=np.float32)
    venv.reset(seed=0)
    for _ in range(WARMUP):
        venv.step(zero)
    envs = venv.unwrapped.envs
    starts = []
    for env in envs:
        d = mujoco.MjData(env.model)
        mujoco.mj_copyData(d, env.model, env.data)
        starts.append(d)
    ticks: list[list[tuple[np.ndarray, list]]] = [[] for _ in envs]
    for env, log in zip(envs, ticks, strict=True):
        tick = env._physics_tick  # a benchmark may look inside: the tick's controls and pushes

        def recorded(env=env, log=log, tick=tick) -> None:
            log.append((env.data.ctrl.copy(), list(env._forces)))
            tick()

        env._physics_tick = recorded
    for _ in range(steps):
        venv.step(zero)
    rec = WalkRecord(
        models=[env.model for env in envs],
        starts=starts,
        ticks=ticks,
        finals=[env.data.qpos.copy() for env in envs],
        pelvis=envs[0].robot.pelvis_id,
        steps=steps,
    )
    venv.close()
    return rec


def replay_walk(rec: WalkRecord, threads: int) -> tuple[float, bool]:
    """Step fresh copies of the recorded robots through their recorded ticks, the robots split
    over ``threads`` threads; ``(seconds, whether every robot ended on its recorded qpos bit
    for bit)``."""
    import mujoco

    from lipgym.envs.perturbations import step_with_forces

    n = len(rec.models)
    datas = []
    for m, start in zip(rec.models, rec.starts, strict=True):
        d = mujoco.MjData(m)
        mujoco.mj_copyData(d, m, start)
        datas.append(d)

    def run(rows: list[int]) -> None:
        for k in range(len(rec.ticks[0])):
            for i in rows:
                d, m = datas[i], rec.models[i]
                ctrl, forces = rec.ticks[i][k]
                d.ctrl[:] = ctrl
                step_with_forces(m, d, rec.pelvis, forces)  # as the env's tick

    groups = [list(range(n))[j::threads] for j in range(threads)]
    tic = time.perf_counter()
    if threads == 1:
        run(groups[0])
    else:
        with ThreadPoolExecutor(threads) as pool:
            list(pool.map(run, groups))
    seconds = time.perf_counter() - tic
    same = all(np.array_equal(d.qpos, q) for d, q in zip(datas, rec.finals, strict=True))
    return seconds, same


def _replay(steps: int, threads: int) -> dict:
    """The physics of 16 walking robots alone: :func:`record_walk` of ``vector 16``'s walk,
    then :func:`replay_walk` on 1 and on ``threads`` threads (each must end on the env's states
    bit for bit)."""
    n = 16
    rec = record_walk(max(steps // n, 20), n)
    out = {}
    for t in sorted({1, threads}):
        seconds, same = replay_walk(rec, t)
        if not same:
            raise RuntimeError("the replayed physics left the env's trajectory")
        out[f"replay{t}"] = n * rec.steps / seconds
    return out


def _vector(steps: int, n: int, workers: int, threads: int) -> dict:
    import gymnasium as gym

    import lipgym  # noqa: F401

    before = _pss_mib()
    venv = gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_workers=workers,
        num_threads=threads,
        **UNBOUNDED,
    )
    zero = np.zeros(venv.action_space.shape, dtype=np.float32)
    venv.reset(seed=0)
    for _ in range(WARMUP):
        venv.step(zero)
    procs = getattr(venv, "_procs", [])
    mem = _pss_mib() + sum(_pss_mib(p.pid) for p in procs) - before
    reps = max(steps // n, 20)
    tic = time.perf_counter()
    for _ in range(reps):
        venv.step(zero)
    out = {"steps_per_s": n * reps / (time.perf_counter() - tic), "memory_mib": mem}
    venv.close()
    return out


def _pinned(steps: int) -> dict:
    import lipgym  # noqa: F401
    from agents.training.vec_env import make_vec_env

    venv = make_vec_env(ENV_ID, 2, 0, env_kwargs=UNBOUNDED, kind="subproc")
    try:
        venv.reset()
        zero = np.zeros((2, *venv.action_space.shape), dtype=np.float32)
        for _ in range(WARMUP):
            venv.step(zero)
        tic = time.perf_counter()
        for _ in range(steps // 2):
            venv.step(zero)
        return {"steps_per_s": 2 * (steps // 2) / (time.perf_counter() - tic)}
    finally:
        venv.close()


def _child(conn, fn, args) -> None:
    conn.send(fn(*args))
    conn.close()


def _in_fresh_process(fn, *args) -> dict:
    """``fn(*args)`` in a freshly spawned (non-daemonic: it may fork workers) process."""
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    proc = ctx.Process(target=_child, args=(child, fn, args))
    proc.start()
    child.close()
    out = parent.recv()
    proc.join()
    return out


def bench(sizes: list[int], steps: int, rounds: int, threads: int) -> dict:
    """Every row once per round in a fresh process, rounds interleaved; medians and ratios."""
    names = [
        "single",
        "raw1",
        f"raw{threads}",
        "replay1",
        f"replay{threads}",
        *[f"vector{n}" for n in sizes],
        "inproc16",
        "pinned",
    ]
    runs: dict[str, list[dict]] = {k: [] for k in dict.fromkeys(names)}
    for r in range(rounds):
        runs["single"].append(_in_fresh_process(_single, steps))
        runs["raw1"].append(_in_fresh_process(_raw, steps, 1))
        runs[f"raw{threads}"].append(_in_fresh_process(_raw, steps, threads))
        replay = _in_fresh_process(_replay, steps, threads)
        for t in sorted({1, threads}):
            runs[f"replay{t}"].append({"steps_per_s": replay[f"replay{t}"]})
        for n in sizes:
            runs[f"vector{n}"].append(_in_fresh_process(_vector, max(steps, 4 * n), n, threads, 1))
        runs["inproc16"].append(_in_fresh_process(_vector, steps, 16, 1, threads))
        runs["pinned"].append(_in_fresh_process(_pinned, steps))
        line = ", ".join(f"{k} {v[-1]['steps_per_s']:.0f}" for k, v in runs.items())
        print(f"round {r + 1}/{rounds}: {line}", flush=True)
    med = {k: float(np.median([x["steps_per_s"] for x in v])) for k, v in runs.items()}
    mem = {n: float(np.median([x["memory_mib"] for x in runs[f"vector{n}"]])) for n in sizes}
    raw1, rawt = med["raw1"], med[f"raw{threads}"]
    rep1, rept = med["replay1"], med[f"replay{threads}"]
    n_sub = runs["raw1"][0]["n_sub"]
    rows = [
        ("single env (gym.make), 1 process", med["single"], ""),
        (f"raw physics, 1 thread ({n_sub} mj_step per env step)", raw1, ""),
        ("  single env / raw 1 thread", med["single"] / raw1, "target >= 0.5"),
        (f"raw physics, {threads} threads", rawt, ""),
        ("walk physics replayed, 1 thread", rep1, ""),
        ("  single env / replay 1 thread", med["single"] / rep1, "target >= 0.5"),
        (f"walk physics replayed, {threads} threads", rept, ""),
        ("PinnedSubprocVecEnv of 2, total", med["pinned"], ""),
    ]
    for n in sizes:
        v = med[f"vector{n}"]
        rows.append(
            (f"vector env N={n} ({threads} worker processes)", v, "must >= 2000" if n == 16 else "")
        )
        goal = "must >= 0.5, target >= 0.75" if n == 16 else ""
        for name, bound in ((f"raw {threads} threads", rawt), (f"replay {threads} threads", rept)):
            rows.append((f"  / {name}", v / bound, goal))
        rows.append(("  memory added (MiB, PSS of all its processes)", mem[n], ""))
    rows.append(
        (f"vector env N=16 in one process ({threads} physics threads)", med["inproc16"], "")
    )
    print(f"\n{'median of ' + str(rounds) + ' rounds, env steps/s':<56}{'value':>10}")
    for name, value, target in rows:
        print(f"{name:<56}{value:>10.2f}  {target}")
    if 16 in sizes:
        v16 = med["vector16"]
        for name, bound, one in (("raw", rawt, raw1), ("replay", rept, rep1)):
            ok_must = v16 >= 2000 and v16 / bound >= 0.5
            ok_target = v16 / bound >= 0.75 and med["single"] / one >= 0.5
            print(
                f"against the {name} bound: must {'ok' if ok_must else 'MISSED'}, "
                f"target {'ok' if ok_target else 'MISSED'}"
            )
    best = max(sizes, key=lambda n: med[f"vector{n}"])
    print(f"fastest N: {best} ({med[f'vector{best}']:.0f} env steps/s)")
    return {"rows": [{"name": n, "value": v, "target": t} for n, v, t in rows], "rounds": runs}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sizes", default="1,4,16,64", help="numbers of robots N, comma separated")
    p.add_argument("--steps", type=int, default=400, help="env steps per measurement (at least)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument(
        "--threads", type=int, default=2, help="worker processes, and threads of the raw bound"
    )
    p.add_argument("--json", help="write the rows and the rounds here")
    args = p.parse_args(argv)
    sizes = [int(x) for x in args.sizes.split(",")]
    if min(sizes) < 1 or args.steps < 1 or args.rounds < 1 or args.threads < 1:
        p.error("--sizes, --steps, --rounds and --threads must be >= 1")
    res = bench(sizes, args.steps, args.rounds, args.threads)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=2)
    return res


if __name__ == "__main__":
    main()
