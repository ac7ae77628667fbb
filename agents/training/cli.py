"""``train.py``: a residual policy on top of the analytical walking controller, trained with
stable-baselines3.

    python train.py [--env lipgym/G1WalkPush-v0] [--algo ppo|sac] [--total-timesteps N]
        [--n-envs N] [--seed S] [--run-dir DIR] [--resume RUN_DIR] [--env-kwargs JSON|k=v ...]

The run directory holds ``config.json`` (every setting, the controller preset, package versions,
git commit, and how the run ended: ``status`` ``"running"``, ``"finished"``, ``"interrupted"`` or
``"crashed"`` with the exception), ``checkpoints/`` (``step_<n>.zip`` +
``step_<n>_vecnormalize.pkl``), ``best/`` (the best model on the fixed evaluation scenario and its
VecNormalize), ``final_model.zip`` and ``final_model_vecnormalize.pkl`` (``crashed_model.zip``
instead when ``learn()`` raised), and TensorBoard logs in ``tb/``. Every write is atomic; Ctrl-C
and SIGTERM save a final checkpoint. ``--resume RUN_DIR`` continues the step count and optimizer
state (and needs the run's VecNormalize where it was trained with one).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym

from agents.cli import (
    add_env_kwargs,
    add_trust_pickle,
    bounded_int,
    env_kwargs_from_args,
    parse_env_kwargs,
    run_command,
)
from agents.training.callbacks import (
    AtomicCheckpointCallback,
    FixedSeedEvalCallback,
    SaveVecNormalizeCallback,
    UpdateThreadsCallback,
    WalkMetricsCallback,
)
from agents.training.checkpoints import (
    ALGOS,
    atomic_write_json,
    find_checkpoint,
    load_model,
    read_run_config,
    read_vecnormalize,
    run_dir_of,
    save_checkpoint,
    vecnormalize_path,
)
from agents.training.hyperparams import load_hyperparams
from agents.training.run_config import (
    EVAL_OVERRIDES,
    SCHEDULE_DEFAULTS,
    git_commit,
    mark_crashed,
    now,
)
from agents.training.safe_checkpoint import has_safe, load_safe, require_trusted, sign_run
from agents.training.vec_env import (
    DEFAULT_SPIN_S,
    VEC_ENV_KINDS,
    check_same_stack,
    make_vec_env,
)
from agents.versions import versions
from lipgym.control import preset_name
from lipgym.envs import make_config
from lipgym.envs.vector_args import usable_cpus
from lipgym.errors import CheckpointError

#: envs of a run unless --n-envs says otherwise: a batch of 16 robots on the batched vector env
#: trains 2× the env steps/s of 4 pinned subprocess envs on 2 CPUs (benchmarks/bench_train.py)
DEFAULT_N_ENVS = 16

__all__ = ["DEFAULT_ENV", "build_parser", "main", "run"]

DEFAULT_ENV = "lipgym/G1WalkPush-v0"


def _saved_schedule(cfg: dict[str, Any]) -> dict[str, int]:
    """The checkpoint/evaluation schedule a run (its ``config.json``) was started with: its
    ``schedule``, or (runs from before it was recorded) the options of its saved command."""
    if "schedule" in cfg:
        return dict(cfg["schedule"])
    cmd = [str(c) for c in cfg.get("command", [])]
    start = next((i + 1 for i, c in enumerate(cmd) if c.endswith("train.py")), len(cmd))
    try:
        old, _ = build_parser().parse_known_args(cmd[start:])
    except SystemExit:
        return {}
    return {k: getattr(old, k) for k in SCHEDULE_DEFAULTS if getattr(old, k) is not None}


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _warm_start(model, venv, args, src_path: Path) -> dict[str, Any]:
    """Initialise ``model`` (and ``venv``'s VecNormalize) from ``src_path`` (``--init-from``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    from agents.training.warm_start import warm_start

    if args.algo != "ppo":
        raise ValueError(f"--init-from supports --algo ppo, got {args.algo!r}")
    src_norm = None
    if has_safe(src_path):  # the pickle-free copy: weights and statistics
        src = load_safe(src_path)
        if src.algo != "ppo":
            raise CheckpointError(f"--init-from {src_path}: a {src.algo} policy, not ppo")
        if isinstance(venv, VecNormalize):
            if src.obs_rms is None:
                raise CheckpointError(f"--init-from {src_path}: trained without VecNormalize")
            src_norm = src
        return warm_start(model, src, venv if src_norm is not None else None, src_norm)
    require_trusted(src_path, _run_config_of(src_path), args.trust_pickle)
    src = load_model(src_path, "ppo", device=args.device)
    if isinstance(venv, VecNormalize):
        npath = vecnormalize_path(src_path)
        if not npath.exists():
            raise CheckpointError(f"--init-from {src_path}: no VecNormalize beside it ({npath})")
        # unpickled without a venv: the source's observation space differs from this one's
        src_norm = read_vecnormalize(npath)
    return warm_start(model, src, venv if src_norm is not None else None, src_norm)


def _run_config_of(model_path: Path) -> dict[str, Any] | None:
    """The config.json of a model's run directory (None where there is none)."""
    try:
        return read_run_config(run_dir_of(Path(model_path)))
    except CheckpointError:
        return None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="train.py", description="Train a residual policy on the analytical controller."
    )
    p.add_argument("--env", default=DEFAULT_ENV, help=f"env id (default {DEFAULT_ENV})")
    p.add_argument("--algo", default="ppo", choices=sorted(ALGOS))
    p.add_argument(
        "--total-timesteps",
        type=bounded_int(0, None, "env steps"),
        default=None,
        help="default: the YAML's",
    )
    p.add_argument(
        "--n-envs",
        type=bounded_int(1, 256, "envs"),
        default=DEFAULT_N_ENVS,
        help=f"1-256 (default {DEFAULT_N_ENVS}: the batched env's throughput grows with the "
        "number of robots; docs/benchmarks.md)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--run-dir", default=None, help="default runs/<algo>-<env>-<time>")
    p.add_argument("--resume", default=None, help="continue the run in this directory")
    add_env_kwargs(p)
    p.add_argument(
        "--init-from",
        default=None,
        help="start the policy (and VecNormalize) from this checkpoint or run directory "
        "(PPO; e.g. a joint residual for action=hybrid, see agents/training/warm_start.py)",
    )
    p.add_argument("--conf-file", default=None, help="hyperparameters (default agents/<algo>.yml)")
    p.add_argument(
        "--checkpoint-freq",
        type=bounded_int(1, None, "env steps"),
        default=None,
        help="env steps (default 50000; a resumed run keeps its own)",
    )
    p.add_argument(
        "--eval-freq",
        type=bounded_int(1, None, "env steps"),
        default=None,
        help="env steps (default 25000; a resumed run keeps its own)",
    )
    p.add_argument(
        "--eval-episodes",
        type=bounded_int(1, 1000, "episodes"),
        default=None,
        help="default 3; a resumed run keeps its own",
    )
    p.add_argument(
        "--vec-env",
        choices=VEC_ENV_KINDS,
        default="batched",
        help="batched: lipgym's vector env, a batch of envs per worker process (the "
        "default); subproc: one process per env; dummy: SB3's DummyVecEnv",
    )
    p.add_argument(
        "--vec-workers",
        type=bounded_int(1, 256, "processes"),
        default=None,
        help="worker processes of the batched env, each stepping a batch of the envs "
        "(default: the usable CPUs)",
    )
    p.add_argument("--no-subproc", action="store_true", help="same as --vec-env dummy")
    p.add_argument(
        "--worker-spin-ms",
        type=float,
        default=1e3 * DEFAULT_SPIN_S,
        help="subprocess workers poll this long for the next action before they sleep "
        "(0: sleep at once, as SB3's SubprocVecEnv)",
    )
    p.add_argument("--no-pin", action="store_true", help="do not pin workers to CPUs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--device", default="cpu")
    add_trust_pickle(p)
    p.add_argument(
        "--torch-threads",
        type=bounded_int(1, 256, "threads"),
        default=1,
        help="torch CPU threads while the envs step (default 1: the env processes need the cores)",
    )
    p.add_argument(
        "--update-threads",
        type=bounded_int(1, 256, "threads"),
        default=None,
        help="torch CPU threads for the gradient updates between rollouts, while the env "
        "processes wait (default: the usable CPUs)",
    )
    return p


def _trained_controller(env_kwargs: dict[str, Any], env_config: dict[str, Any] | None) -> dict:
    """``env_kwargs`` of a resumed run with the controller its ``env_config`` stored (its
    preset and the options away from it), whatever its env id registers now: a run trained
    on the ``classic`` controller resumes on it."""
    if not env_config or "controller" not in env_config:
        return env_kwargs
    from agents.evaluation.priors import interface_of

    own = interface_of({"controller": env_config["controller"]})  # its preset and options
    kept = {k: v for k, v in env_kwargs.items() if k.split(".")[0] != "controller"}
    return {**kept, **own}


def main(argv: list[str] | None = None) -> Path:
    """Parse ``argv`` and train; the run directory. Bad options exit 2 (argparse); a
    :class:`CheckpointError` names the file; an exception in ``learn()`` is recorded in the
    run's ``config.json`` (``status: "crashed"``) and raised again."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not 0.0 <= args.worker_spin_ms <= 100.0:
        parser.error(f"--worker-spin-ms must be in [0, 100], got {args.worker_spin_ms}")
    if args.resume and args.init_from:
        parser.error("--init-from starts a new run; it cannot be combined with --resume")
    if not args.resume:
        try:
            gym.spec(args.env)  # a wrong id fails here, before any process starts
        except gym.error.Error as exc:
            parser.error(f"--env: {exc}")
    import torch

    torch.set_num_threads(args.torch_threads)
    update_threads = usable_cpus() if args.update_threads is None else args.update_threads
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    resume_from = None
    if args.resume:
        run_dir = Path(args.resume)
        if not (run_dir / "config.json").exists():
            raise CheckpointError(f"--resume {run_dir}: no config.json there")
        saved = read_run_config(run_dir)
        resume_from = find_checkpoint(run_dir, latest=True)
        if resume_from.suffix != ".zip":
            raise CheckpointError(
                f"--resume {run_dir}: {resume_from.name} holds the policy only (a shipped "
                "checkpoint); resuming needs the SB3 zip with its optimizer state"
            )
        require_trusted(resume_from, saved, args.trust_pickle)
        env_id, algo = saved["env"], saved["algo"]
        env_kwargs = _trained_controller(
            parse_env_kwargs([json.dumps(saved["env_kwargs"])]), saved.get("env_config")
        )
        seed, n_envs = saved["seed"], saved["n_envs"]
        hp = saved["hyperparams"]
        total = saved["total_timesteps"] if args.total_timesteps is None else args.total_timesteps
    else:
        env_id, algo, seed, n_envs = args.env, args.algo, args.seed, args.n_envs
        env_kwargs = env_kwargs_from_args(parser, args.env_kwargs, gym.spec(env_id).kwargs)
        hp = load_hyperparams(algo, env_id, args.conf_file)
        total = hp["n_timesteps"] if args.total_timesteps is None else args.total_timesteps
        stamp = time.strftime("%Y%m%d-%H%M%S")
        default = Path("runs") / f"{algo}-{env_id.split('/')[-1]}-{stamp}"
        run_dir = Path(args.run_dir) if args.run_dir else default
    # the schedule of the run being continued, unless given again
    saved_sched = _saved_schedule(saved) if resume_from is not None else {}
    for name, default in SCHEDULE_DEFAULTS.items():
        if getattr(args, name) is None:
            setattr(args, name, saved_sched.get(name, default))
    base = gym.spec(env_id).kwargs or {}
    full_cfg = make_config(None, **{**base, **env_kwargs})  # validates every override
    run_dir.mkdir(parents=True, exist_ok=True)
    config = (
        saved
        if resume_from is not None
        else {
            "env": env_id,
            "algo": algo,
            "seed": seed,
            "n_envs": n_envs,
            "total_timesteps": total,
            "env_kwargs": env_kwargs,
            "env_config": dataclasses.asdict(full_cfg),
            "controller_preset": preset_name(full_cfg.controller),
            "hyperparams": hp,
            "versions": versions(),
            "git_commit": git_commit(),
            "command": [sys.executable, *sys.argv] if argv is None else ["train.py", *argv],
            "started": now(),
            "eval_layout": "env-per-episode",  # see eval_env below; agents.tools.curves reads it
            "schedule": {name: getattr(args, name) for name in SCHEDULE_DEFAULTS},
            "init_from": str(find_checkpoint(args.init_from)) if args.init_from else None,
        }
    )
    if resume_from is not None:
        config.setdefault("resumed", []).append({"from": str(resume_from), "at": now()})
        config["total_timesteps"] = total
    else:
        sign_run(config)  # its pickles may be loaded here again (safe_checkpoint.written_here)
    atomic_write_json(run_dir / "config.json", config)

    # a resumed part of a run gets fresh episodes: its env seeds start past the steps already taken
    env_seed = seed if resume_from is None else seed + 1_000_003 * len(config["resumed"])
    kind = "dummy" if args.no_subproc else args.vec_env
    venv = make_vec_env(
        env_id,
        n_envs,
        env_seed,
        env_kwargs,
        kind=kind,
        pin=not args.no_pin,
        spin_s=1e-3 * args.worker_spin_ms,
        num_workers=args.vec_workers,
    )
    eval_kwargs = {**env_kwargs, **EVAL_OVERRIDES}
    # one env per evaluation episode, each reseeded (seed + 10000 + i) before every evaluation
    # and running exactly one episode: the same episodes every time, whatever the policy does
    # (one env running them in a row would draw each episode's pushes after the previous one's
    # observation noise, so the episodes after the first would depend on how long it lasted).
    # It is wrapped as the training env is (the batched env's VecMonitor included), in this
    # process: SB3 syncs the VecNormalize statistics by walking both stacks level by level.
    eval_env = make_vec_env(
        env_id,
        args.eval_episodes,
        seed + 10_000,
        eval_kwargs,
        kind="batched" if kind == "batched" else "dummy",
        num_workers=1,
    )
    norm = hp.get("normalize")
    if resume_from is not None:
        if norm:
            npath = vecnormalize_path(resume_from)
            if not npath.exists():
                raise CheckpointError(
                    f"--resume {run_dir}: the run was trained with VecNormalize but {npath} "
                    "is missing (training on raw observations would not continue the run)"
                )
            normalized = read_vecnormalize(npath)
            normalized.set_venv(venv)
            venv = normalized
            venv.training = True
        model = load_model(resume_from, algo, env=venv, device=args.device)
        print(f"resuming {resume_from} at {model.num_timesteps} steps")
    else:
        if norm:
            venv = VecNormalize(venv, gamma=hp["algo_kwargs"].get("gamma", 0.99), **norm)
        model = ALGOS[algo](
            hp["policy"],
            venv,
            seed=seed,
            verbose=0,
            device=args.device,
            tensorboard_log=str(run_dir / "tb"),
            **hp["algo_kwargs"],
        )
        if args.init_from:
            src_path = Path(config["init_from"])
            print(f"warm start from {src_path}: {_warm_start(model, venv, args, src_path)}")
    if norm:
        eval_env = VecNormalize(
            eval_env,
            training=False,
            norm_reward=False,
            **{k: v for k, v in norm.items() if k != "norm_reward"},
        )
    check_same_stack(venv, eval_env)  # a mismatch fails here, not at the first evaluation
    per_env = max(1, n_envs)
    callbacks = CallbackList(
        [
            AtomicCheckpointCallback(args.checkpoint_freq, run_dir / "checkpoints"),
            FixedSeedEvalCallback(
                seed + 10_000,
                eval_env,
                best_model_save_path=None,
                n_eval_episodes=args.eval_episodes,
                eval_freq=max(1, args.eval_freq // per_env),
                log_path=str(run_dir / "eval"),
                deterministic=True,
                callback_on_new_best=SaveVecNormalizeCallback(run_dir / "best"),
                resume=resume_from is not None,
                verbose=0,
            ),
            WalkMetricsCallback(),
            UpdateThreadsCallback(args.torch_threads, update_threads),
        ]
    )
    remaining = max(0, total - model.num_timesteps)
    t0 = time.perf_counter()
    interrupted = False
    crash: Exception | None = None
    # SIGTERM (kill, a job scheduler) stops like Ctrl-C: a final checkpoint and the wall time.
    # Installed after the workers forked, so they keep the default action.
    previous = signal.signal(signal.SIGTERM, _raise_interrupt)
    try:
        config["status"] = "running"  # the signal that training has started
        atomic_write_json(run_dir / "config.json", config)
        print(f"training started: {run_dir}", flush=True)
        if remaining > 0:  # 0 steps: the model as loaded (no reset updates VecNormalize)
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                reset_num_timesteps=resume_from is None,
                progress_bar=not args.no_progress,
                tb_log_name="run",
            )
    except KeyboardInterrupt:
        interrupted = True
        print("interrupted: saving a final checkpoint")
    except Exception as exc:  # recorded as crashed below, then raised again
        crash = exc
    finally:
        signal.signal(signal.SIGTERM, previous)
        config["num_timesteps"] = int(model.num_timesteps)
        config["wall_time_s"] = config.get("wall_time_s", 0.0) + time.perf_counter() - t0
        config["interrupted"] = interrupted
        if crash is None:
            path, _ = save_checkpoint(model, run_dir / "final_model.zip")
            config["status"] = "interrupted" if interrupted else "finished"
            config["finished"] = now()
        else:
            mark_crashed(config, crash)
            config.pop("finished", None)  # from an earlier, finished part of a resumed run
            try:  # the model as it was when it raised, for a look; never the final model
                save_checkpoint(model, run_dir / "crashed_model.zip")
            except Exception as save_exc:
                config["crash"]["save_error"] = f"{type(save_exc).__name__}: {save_exc}"
        atomic_write_json(run_dir / "config.json", config)
        for env in (venv, eval_env):
            try:
                env.close()
            except (BrokenPipeError, EOFError, ConnectionResetError):
                pass  # a signal to the whole process group ended the env workers already
    if crash is not None:
        print(f"training crashed: {type(crash).__name__}: {crash} (recorded in {run_dir})")
        raise crash
    print(f"saved {path} ({model.num_timesteps} steps) in {run_dir}")
    return run_dir


def run(argv: list[str] | None = None) -> None:
    """The script: :func:`main`, a :class:`CheckpointError` as exit status 2."""
    run_command(main, argv)
