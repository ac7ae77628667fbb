"""Learning curves of train.py runs: episode reward, fixed-seed eval survival and distance vs steps.

    python -m agents.tools.curves RUN_DIR [RUN_DIR ...] [--labels a b ...] [--plan-only]
        [--out results/learning_curves.png] [--json curves.json]

Each run directory of ``train.py`` holds ``eval/evaluations.npz`` (SB3's ``EvalCallback`` log:
the fixed-seed evaluation episodes' returns and lengths at each evaluation, the first one on the
untrained policy) and ``tb/`` (TensorBoard: ``rollout/ep_rew_mean``, the training episodes' mean
return). An evaluation episode *survives* when it reaches the env's episode limit
(``env_config.max_episode_steps`` in the run's ``config.json``). ``--plan-only`` runs the zero
residual (the analytical controller, ``prior="plan"``) on the very evaluation episodes of the
first run (same env id, evaluation overrides and seed) and draws its survival as a line.
"""

from __future__ import annotations

import argparse
import json
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["RunCurves", "load_run", "plan_only_eval", "plot_learning_curves"]


@dataclass(frozen=True)
class RunCurves:
    """One run's curves.

    Attributes:
        name: the label.
        eval_steps: env steps at each evaluation.
        eval_return: mean return of the evaluation episodes (the run's own reward).
        eval_survival: fraction of evaluation episodes that reached the episode limit.
        eval_distance: mean distance walked along the world x axis per evaluation episode (m;
            the evaluation command is 0.25 m/s straight ahead); [] for runs without
            ``eval/walk.npz``.
        train_steps: env steps of each ``rollout/ep_rew_mean`` point ([] without TensorBoard).
        train_return: mean return of the last 100 training episodes at those steps.
        num_timesteps: env steps trained (``config.json``; the last eval step if unfinished).
        wall_time_s: training wall time (``config.json``; None while it runs or if it was
            stopped hard).
        shipped_step: for a directory written by :mod:`agents.tools.ship`, the env steps of the
            checkpoint it holds (the curves go on past it: the logs are the whole run's).
        shipped_wall_time_s: the wall time from the run's start to that checkpoint.
    """

    name: str
    eval_steps: list[int]
    eval_return: list[float]
    eval_survival: list[float]
    eval_distance: list[float]
    train_steps: list[int]
    train_return: list[float]
    num_timesteps: int
    wall_time_s: float | None
    shipped_step: int | None = None
    shipped_wall_time_s: float | None = None


#: the training return of a shipped run directory (``agents.tools.ship`` writes it from the
#: run's TensorBoard ``rollout/ep_rew_mean``, so a shipped checkpoint carries no event files)
TRAIN_RETURN_FILE = "eval/train_return.json"


def tensorboard_scalar(tb_dir: Path, tag: str) -> tuple[list[int], list[float]]:
    """``(steps, values)`` of the scalar ``tag`` in the TensorBoard event files under ``tb_dir``
    (the last value per step; ``([], [])`` where there are none)."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    steps: dict[int, float] = {}
    for events in sorted(tb_dir.rglob("events.out.tfevents.*")):
        acc = EventAccumulator(str(events.parent), size_guidance={"scalars": 0})
        acc.Reload()
        if tag in acc.Tags().get("scalars", []):
            steps.update({int(e.step): float(e.value) for e in acc.Scalars(tag)})
    keys = sorted(steps)
    return keys, [steps[k] for k in keys]


def load_run(run_dir: str | Path, name: str | None = None) -> RunCurves:
    """The curves of one ``train.py`` run directory.

    Raises:
        FileNotFoundError: no ``config.json`` or no ``eval/evaluations.npz`` there.
    """
    run_dir = Path(run_dir)
    cfg_path, npz_path = run_dir / "config.json", run_dir / "eval" / "evaluations.npz"
    for path in (cfg_path, npz_path):
        if not path.exists():
            rel = path.relative_to(run_dir)
            raise FileNotFoundError(f"{run_dir}: no {rel} (not a train.py run?)")
    cfg = json.loads(cfg_path.read_text())
    limit = int(cfg["env_config"]["max_episode_steps"])
    with np.load(npz_path) as d:
        steps = [int(s) for s in d["timesteps"]]
        returns = [float(np.mean(r)) for r in d["results"]]
        survival = [float(np.mean(np.asarray(n) >= limit)) for n in d["ep_lengths"]]
    shipped = cfg.get("shipped_from") or {}  # agents.tools.ship: the shipped checkpoint's steps
    distance: list[float] = []
    walk = run_dir / "eval" / "walk.npz"
    if walk.exists():
        with np.load(walk) as d:
            distance = [float(np.mean(x)) for x in d["distance_m"]]
    shipped_return = run_dir / TRAIN_RETURN_FILE
    if shipped_return.exists():
        train = json.loads(shipped_return.read_text())
        train_steps, train_return = train["steps"], train["ep_rew_mean"]
    else:
        train_steps, train_return = tensorboard_scalar(run_dir / "tb", "rollout/ep_rew_mean")
    return RunCurves(
        name=name or run_dir.name,
        eval_steps=steps,
        eval_return=returns,
        eval_survival=survival,
        eval_distance=distance,
        train_steps=train_steps,
        train_return=train_return,
        num_timesteps=int(cfg.get("num_timesteps", steps[-1] if steps else 0)),
        wall_time_s=cfg.get("wall_time_s"),
        shipped_step=shipped.get("num_timesteps"),
        shipped_wall_time_s=shipped.get("wall_time_s"),
    )


def _eval_setting(run_dir: str | Path) -> tuple[dict[str, Any], dict[str, Any], int]:
    """A run's config, its env kwargs without ``prior`` and its evaluation episode count."""
    run_dir = Path(run_dir)
    cfg = json.loads((run_dir / "config.json").read_text())
    with np.load(run_dir / "eval" / "evaluations.npz") as d:
        episodes = int(np.asarray(d["ep_lengths"]).shape[1])
    return cfg, {k: v for k, v in cfg["env_kwargs"].items() if k != "prior"}, episodes


def _eval_signature(run_dir: str | Path) -> str:
    """What sets a run's evaluation episodes for :func:`plan_only_eval` (as a JSON key)."""
    cfg, kwargs, episodes = _eval_setting(run_dir)
    keys = (cfg["env"], kwargs, cfg["seed"], episodes, cfg.get("eval_layout"))
    return json.dumps(keys, sort_keys=True)


def plan_only_eval(run_dir: str | Path) -> dict[str, float]:
    """The plan-only controller on the evaluation episodes of ``run_dir``'s training run.

    Rebuilds ``train.py``'s evaluation env (the run's env id, its env kwargs without ``prior``
    and the evaluation overrides, seeded ``seed + 10000``) and runs as many episodes as the run's
    evaluations did with the zero action through SB3's ``evaluate_policy``, the loop the
    training's evaluation callback runs. The zero action is plan-only for both ``action``
    settings, and keeping the run's ``action`` keeps its episodes: the observation size sets how
    many noise draws the env's random stream gives per step, and so the pushes that follow.
    Returns ``{"survival", "return", "distance_m", "episodes"}`` (the return under the run's
    reward weights).
    """
    from stable_baselines3.common.evaluation import evaluate_policy

    from agents.plan_only import PlanOnlyAgent
    from agents.training.run_config import EVAL_OVERRIDES
    from agents.training.vec_env import make_vec_env

    cfg, kwargs, episodes = _eval_setting(run_dir)
    kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()}
    seed = int(cfg["seed"]) + 10_000
    # train.py's evaluation layout: one env per episode (runs before it: one env in a row)
    n_envs = episodes if cfg.get("eval_layout") == "env-per-episode" else 1
    env = make_vec_env(cfg["env"], n_envs, seed, {**kwargs, **EVAL_OVERRIDES}, subproc=False)
    env.seed(seed)
    start: dict[int, float] = {}  # env index → CoM x at the episode's first step
    distances: list[float] = []

    def distance(locals_: dict[str, Any], _globals: dict[str, Any]) -> None:
        i, info = int(locals_["i"]), locals_["info"]
        if "com" in info:
            start.setdefault(i, float(info["com"][0]))
            if locals_["done"]:
                distances.append(float(info["com"][0]) - start.pop(i))

    returns, lengths = evaluate_policy(
        PlanOnlyAgent(env.action_space),
        env,
        n_eval_episodes=episodes,
        deterministic=True,
        return_episode_rewards=True,
        callback=distance,
        warn=False,
    )
    env.close()
    limit = int(cfg["env_config"]["max_episode_steps"])
    return {
        "survival": float(np.mean(np.asarray(lengths) >= limit)),
        "return": float(np.mean(returns)),
        "distance_m": float(np.mean(distances)) if distances else 0.0,
        "episodes": episodes,
    }


def plot_learning_curves(
    runs: list[RunCurves], out: str | Path, plan_only: dict[str, float] | None = None
) -> Path:
    """Three panels vs env steps, PNG at ``out``: training episode return, eval survival and
    eval distance walked (``plan_only``'s survival and distance as dashed lines; a shipped
    checkpoint's step as a dotted vertical line)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from agents.evaluation.report import legend_below

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig, (a1, a2, a3) = plt.subplots(1, 3, figsize=(15, 3.8))
    for run in runs:
        (line,) = a1.plot(np.asarray(run.train_steps) / 1e6, run.train_return, label=run.name)
        steps = np.asarray(run.eval_steps) / 1e6
        a2.plot(steps, run.eval_survival, "o-", color=line.get_color(), label=run.name)
        if run.eval_distance:
            a3.plot(steps, run.eval_distance, "o-", color=line.get_color(), label=run.name)
        if run.shipped_step is not None:
            for ax in (a1, a2, a3):
                ax.axvline(run.shipped_step / 1e6, color=line.get_color(), ls=":", lw=1)
    if plan_only is not None:
        for ax, key, fmt in ((a2, "survival", "{:.0%}"), (a3, "distance_m", "{:.2f} m")):
            value = plan_only[key]
            ax.axhline(value, color="k", ls="--", lw=1, label=f"plan-only ({fmt.format(value)})")
    a3.set(
        xlabel="env steps (M)",
        ylabel="distance walked per eval episode (m)",
        title="eval: 0.25 m/s for 20 s",
    )
    a1.set(
        xlabel="env steps (M)",
        ylabel="training episode return",
        title="reward (each run's own weights)",
    )
    a2.set(
        xlabel="env steps (M)",
        ylabel="eval survival",
        ylim=(-0.05, 1.05),
        title="fixed-seed eval episodes",
    )
    for ax in (a1, a2, a3):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    legend_below(fig, a2, max_columns=3, fontsize=9)  # the runs, then plan-only's line
    fig.savefig(out, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> dict[str, Any]:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("runs", nargs="+", help="train.py run directories")
    p.add_argument("--labels", nargs="*", default=None, help="one per run (default: dir names)")
    p.add_argument("--plan-only", action="store_true", help="the plan-only survival line")
    p.add_argument(
        "--out", default="results/learning_curves.png", help="PNG path (default under results/)"
    )
    p.add_argument("--json", default=None, help="write the curves here")
    p.add_argument(
        "--each", action="store_true", help="also one PNG per run beside --out (<out>_<label>.png)"
    )
    args = p.parse_args(argv)
    if args.labels is not None and len(args.labels) != len(args.runs):
        raise SystemExit(f"--labels: {len(args.labels)} labels for {len(args.runs)} runs")
    labels = args.labels or [None] * len(args.runs)
    runs = [load_run(r, n) for r, n in zip(args.runs, labels, strict=True)]
    # plan-only on each run's own evaluation episodes, once per distinct evaluation setting
    bases: dict[str, dict[str, float]] = {}
    own: list[dict[str, float] | None] = []
    for r in args.runs:
        if not args.plan_only:
            own.append(None)
            continue
        key = _eval_signature(r)
        if key not in bases:
            bases[key] = plan_only_eval(r)
        own.append(bases[key])
    base = own[0]  # the combined figure: the first run's evaluation episodes
    path = plot_learning_curves(runs, args.out, base)
    print(f"wrote {path}")
    if args.each:
        for run, run_base in zip(runs, own, strict=True):
            slug = re.sub(r"[^A-Za-z0-9]+", "-", run.name).strip("-").lower()
            out = path.with_name(f"{path.stem}_{slug}.png")
            print(f"wrote {plot_learning_curves([run], out, run_base)}")
    for run in runs:
        last = run.eval_survival[-1] if run.eval_survival else float("nan")
        wall = "—" if run.wall_time_s is None else f"{run.wall_time_s / 60:.1f} min"
        line = f"{run.name:>24}: {run.num_timesteps:>9d} steps, {wall}, eval survival {last:.0%}"
        if run.shipped_step is not None:
            line += f"; shipped: step {run.shipped_step}"
            if run.shipped_wall_time_s is not None:
                line += f" at {run.shipped_wall_time_s / 60:.1f} min"
        print(line)
    report = {"runs": [asdict(r) for r in runs], "plan_only": base, "plan_only_each": own}
    if args.json:
        from agents.training.checkpoints import atomic_write_json

        atomic_write_json(args.json, report)
    return report


if __name__ == "__main__":
    main()
