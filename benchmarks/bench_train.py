"""Benchmark of PPO training throughput (env steps/s, rollouts and updates included) per vec env.

    python benchmarks/bench_train.py [--steps 8192] [--rounds 2] [--env lipgym/G1WalkPush-v0]

Trains PPO with ``agents/ppo.yml``'s hyperparameters (as ``train.py``: one torch thread in the
rollouts, the usable CPUs in the updates between them) for
``--steps`` env steps from scratch, once per round for each setup, side by side in one run:
``DummyVecEnv`` of 4 (one process), SB3's ``SubprocVecEnv`` of 2, and
``agents.training.vec_env.PinnedSubprocVecEnv`` of 2 with blocking and with polling workers, and
of 4, and lipgym's batched vector env (``train.py``'s default) of 4 and of 16 robots on 2
worker processes. Prints the median steps/s of each setup and its ratio to the
``DummyVecEnv``, then ``train.py``'s default against the fastest other setup and against the
pinned polling env of 2 round by round (the setups of one round run minutes apart, so on a
machine whose speed drifts the median of those paired ratios is the steadier figure).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import lipgym  # noqa: F401  (registers the ids)
from agents.training.callbacks import UpdateThreadsCallback
from agents.training.hyperparams import load_hyperparams
from agents.training.vec_env import make_vec_env
from lipgym.envs.vector_args import usable_cpus

SETUPS = (
    ("DummyVecEnv of 4 (one process)", "dummy", 4, {}),
    ("SB3 SubprocVecEnv of 2", "sb3", 2, {}),
    ("PinnedSubprocVecEnv of 2, workers block", "pinned", 2, {"spin_s": 0.0}),
    ("PinnedSubprocVecEnv of 2, polling workers", "pinned", 2, {}),
    ("PinnedSubprocVecEnv of 4", "pinned", 4, {}),
    ("batched vector env of 4, 2 workers", "batched", 4, {"num_workers": 2}),
    ("batched vector env of 16, 2 workers (train.py default)", "batched", 16, {"num_workers": 2}),
)


#: the setup the goal's 735 env steps/s was measured on
POLLING_2 = SETUPS[3][0]


def _venv(env_id: str, kind: str, n: int, kwargs: dict):
    if kind == "sb3":
        from stable_baselines3.common.env_util import make_vec_env as sb3_make_vec_env
        from stable_baselines3.common.vec_env import SubprocVecEnv

        return sb3_make_vec_env(
            env_id,
            n_envs=n,
            seed=0,
            vec_env_cls=SubprocVecEnv,
            vec_env_kwargs={"start_method": "fork"},
        )
    if kind == "batched":
        return make_vec_env(env_id, n, 0, kind="batched", **kwargs)
    return make_vec_env(env_id, n, 0, subproc=kind == "pinned", **kwargs)


def train_steps_per_s(
    env_id: str, kind: str, n: int, kwargs: dict, steps: int, threads: UpdateThreadsCallback
) -> float:
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    hp = load_hyperparams("ppo", env_id)
    venv = VecNormalize(_venv(env_id, kind, n, kwargs), **(hp.get("normalize") or {}))
    try:
        model = PPO(hp["policy"], venv, seed=0, device="cpu", verbose=0, **hp["algo_kwargs"])
        tic = time.perf_counter()
        model.learn(steps, callback=threads)
        return model.num_timesteps / (time.perf_counter() - tic)
    finally:
        venv.close()


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--env", default="lipgym/G1WalkPush-v0")
    p.add_argument("--steps", type=int, default=8192, help="env steps per training (≥ 4096)")
    p.add_argument("--rounds", type=int, default=2)
    p.add_argument(
        "--update-threads",
        type=int,
        default=None,
        help="torch threads in the updates (default: the usable CPUs, as train.py)",
    )
    args = p.parse_args(argv)
    update_threads = usable_cpus() if args.update_threads is None else args.update_threads
    threads = UpdateThreadsCallback(1, update_threads)  # checks the count
    if args.steps < 4096:
        raise ValueError(f"--steps must be >= 4096 (one rollout of 4 envs), got {args.steps}")
    runs: dict[str, list[float]] = {name: [] for name, *_ in SETUPS}
    for r in range(args.rounds):
        for name, kind, n, kwargs in SETUPS:
            runs[name].append(train_steps_per_s(args.env, kind, n, kwargs, args.steps, threads))
            print(f"round {r + 1}: {name}: {runs[name][-1]:.0f} steps/s", flush=True)
    med = {k: float(np.median(v)) for k, v in runs.items()}
    base = med[SETUPS[0][0]]
    print(
        f"\n{args.env}, PPO (agents/ppo.yml), {args.steps} steps, median of {args.rounds}, "
        f"{update_threads} update thread(s)"
    )
    print(f"{'setup':<58}{'steps/s':>9}{'vs dummy':>10}")
    for name, value in med.items():
        print(f"{name:<58}{value:>9.0f}{value / base:>9.2f}×")
    default = SETUPS[-1][0]
    others = [name for name, kind, *_ in SETUPS if kind != "batched"]
    best = max(others, key=med.get)
    print(f"train.py's default / the fastest other ({best}): {med[default] / med[best]:.2f}×")
    # paired by round (the setups of a round ran minutes apart, those of two rounds further):
    # on a machine whose speed drifts, the median of these is the steadier figure
    for label, pick in (
        ("the fastest other setup of the round", lambda r: max(runs[k][r] for k in others)),
        (POLLING_2, lambda r: runs[POLLING_2][r]),
    ):
        ratios = [runs[default][r] / pick(r) for r in range(args.rounds)]
        listed = ", ".join(f"{x:.2f}×" for x in ratios)
        mid = float(np.median(ratios))
        print(f"per round, train.py's default / {label}: {listed} (median {mid:.2f}×)")
    return {"env": args.env, "steps": args.steps, "rounds": runs, "update_threads": update_threads}


if __name__ == "__main__":
    main()
