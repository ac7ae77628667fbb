"""SB3 callbacks for lipgym training: atomic checkpoints, walking metrics in TensorBoard, and
torch threads by phase."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

from agents.training.checkpoints import save_checkpoint

__all__ = [
    "AtomicCheckpointCallback",
    "FixedSeedEvalCallback",
    "SaveVecNormalizeCallback",
    "UpdateThreadsCallback",
    "WalkMetricsCallback",
]


class FixedSeedEvalCallback(EvalCallback):
    """An :class:`EvalCallback` that reseeds its env before every evaluation, so each
    evaluation runs the very same episodes (a fixed scenario): give it a VecEnv of
    ``n_eval_episodes`` envs (SB3's ``evaluate_policy`` then runs one episode in each)."""

    def __init__(
        self, eval_seed: int, *args, eval_at_start: bool = True, resume: bool = False, **kwargs
    ) -> None:
        super().__init__(*args, **kwargs)
        self.eval_seed = int(eval_seed)
        self.eval_at_start = eval_at_start
        self.resume = resume
        self._walk: dict[str, list] = {"timesteps": [], "distance_m": [], "com_error_m": []}
        self._episode: dict[int, list[tuple[float, float]]] = {}  # env → (CoM x, |CoM − plan|)
        self._distance: list[float] = []
        self._com_error: list[float] = []

    def _init_callback(self) -> None:
        super()._init_callback()
        if self.resume and self.log_path is not None:
            self._load_history()

    def _load_history(self) -> None:
        """Continue a resumed run's evaluation logs (``evaluations.npz``, ``walk.npz``) instead
        of overwriting them, and its best mean reward (``best/`` is replaced only by a better
        one). Evaluations with another number of episodes than this one's are not kept."""
        path = Path(f"{self.log_path}.npz")  # EvalCallback's np.savez(log_path, ...)
        if not path.exists():
            return
        old = np.load(path)
        results = old["results"]
        if results.ndim != 2 or results.shape[1] != self.n_eval_episodes:
            return
        self.evaluations_timesteps = [int(t) for t in old["timesteps"]]
        self.evaluations_results = [list(r) for r in results]
        self.evaluations_length = [list(r) for r in old["ep_lengths"]]
        self.best_mean_reward = float(results.mean(axis=1).max())
        walk = path.with_name("walk.npz")
        if walk.exists():
            w = np.load(walk, allow_pickle=True)
            self._walk = {
                k: [list(x) for x in w[k]] if k != "timesteps" else list(w[k]) for k in self._walk
            }

    def _log_success_callback(self, locals_: dict, globals_: dict) -> None:
        """Also collect, per evaluation episode, the distance walked along the world x axis
        (the evaluation command is straight forward) and the mean CoM error against the plan."""
        super()._log_success_callback(locals_, globals_)
        info, env = locals_["info"], int(locals_.get("i", 0))
        steps = self._episode.setdefault(env, [])
        if "com" in info and "com_ref" in info:
            com = np.asarray(info["com"])
            steps.append((float(com[0]), float(np.hypot(*(com[:2] - info["com_ref"])))))
        if locals_["done"] and steps:
            self._distance.append(steps[-1][0] - steps[0][0])
            self._com_error.append(float(np.mean([e[1] for e in steps])))
            self._episode[env] = []

    def _evaluate(self) -> bool:
        self.eval_env.seed(self.eval_seed)
        self._distance, self._com_error, self._episode = [], [], {}
        n = len(self.evaluations_timesteps)
        out = super()._on_step()
        if self.log_path is not None and len(self.evaluations_timesteps) > n:
            self._walk["timesteps"].append(self.num_timesteps)
            self._walk["distance_m"].append(self._distance)
            self._walk["com_error_m"].append(self._com_error)
            np.savez(Path(self.log_path).with_name("walk.npz"), **self._walk)
            if self._distance:
                self.logger.record("eval/distance_m", float(np.mean(self._distance)))
                self.logger.record("eval/com_error_m", float(np.mean(self._com_error)))
        return out

    def _on_step(self) -> bool:
        if self.eval_freq <= 0:
            return super()._on_step()
        if self.n_calls == 1 and self.eval_at_start and self.eval_freq > 1:
            # the learning curve's first point: the untrained policy (one vec step in)
            n_calls, self.n_calls = self.n_calls, self.eval_freq
            try:
                return self._evaluate()
            finally:
                self.n_calls = n_calls
        if self.n_calls % self.eval_freq == 0:
            return self._evaluate()
        return super()._on_step()


class AtomicCheckpointCallback(BaseCallback):
    """Every ``save_freq`` env steps (summed over envs), write ``step_<n>.zip`` and its
    VecNormalize into ``save_dir`` atomically."""

    def __init__(self, save_freq: int, save_dir: str | Path, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.save_freq = max(1, int(save_freq))
        self.save_dir = Path(save_dir)
        self._next = self.save_freq

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.save_freq
            path, _ = save_checkpoint(self.model, self.save_dir / f"step_{self.num_timesteps}.zip")
            if self.verbose:
                print(f"checkpoint {path}")
        return True


class UpdateThreadsCallback(BaseCallback):
    """Torch CPU threads by phase: ``rollout_threads`` while the envs step (the env processes
    need the cores), ``update_threads`` for the gradient updates between rollouts (the env
    processes wait then). Restores ``rollout_threads`` when training ends.

    The thread count changes speed, not results, where torch's CPU kernels split work without
    reordering sums: PPO's MLP updates on this project's torch build gave the same parameters,
    bit for bit, with 1 and 2 update threads (docs/benchmarks.md, training throughput).
    """

    def __init__(self, rollout_threads: int = 1, update_threads: int = 1) -> None:
        super().__init__(0)
        for name, value in (
            ("rollout_threads", rollout_threads),
            ("update_threads", update_threads),
        ):
            if not (isinstance(value, int) and 1 <= value <= 256):
                raise ValueError(f"{name} must be an int in [1, 256], got {value!r}")
        self.rollout_threads = rollout_threads
        self.update_threads = update_threads

    def _set(self, n: int) -> None:
        import torch

        if torch.get_num_threads() != n:
            torch.set_num_threads(n)

    def _on_training_start(self) -> None:
        self._set(self.rollout_threads)

    def _on_rollout_start(self) -> None:
        self._set(self.rollout_threads)

    def _on_rollout_end(self) -> None:
        self._set(self.update_threads)

    def _on_step(self) -> bool:
        return True

    def _on_training_end(self) -> None:
        self._set(self.rollout_threads)


class SaveVecNormalizeCallback(BaseCallback):
    """Used as ``EvalCallback(callback_on_new_best=...)``: save the VecNormalize beside
    ``best_model.zip`` (atomically, through :func:`save_checkpoint`)."""

    def __init__(self, best_dir: str | Path) -> None:
        super().__init__(0)
        self.best_dir = Path(best_dir)

    def _on_step(self) -> bool:
        save_checkpoint(self.model, self.best_dir / "best_model.zip")
        return True


class WalkMetricsCallback(BaseCallback):
    """Log the mean of each ``info["reward_terms"]`` entry and walking metrics per rollout:
    ``reward_terms/<name>``, ``walk/termination_rate``, ``walk/episode_steps``,
    ``walk/velocity_error``, ``walk/com_error``, ``walk/push_impulse_Ns``."""

    def __init__(self) -> None:
        super().__init__(0)
        self._sums: dict[str, float] = defaultdict(float)
        self._n = 0
        self._ends = self._terminated = 0
        self._lengths: list[int] = []

    def _on_step(self) -> bool:
        for info, done in zip(self.locals["infos"], self.locals["dones"], strict=False):
            terms = info.get("reward_terms")
            if terms:
                self._n += 1
                for k, v in terms.items():
                    self._sums[f"reward_terms/{k}"] += v
                cmd = np.asarray(info.get("command", [0, 0, 0]))[:2]
                self._sums["walk/velocity_error"] += float(
                    np.hypot(*(np.asarray(info.get("velocity_avg", cmd)) - cmd))
                )
                com, ref = info.get("com"), info.get("com_ref")
                if com is not None and ref is not None:
                    self._sums["walk/com_error"] += float(np.hypot(*(com[:2] - ref)))
                self._sums["walk/push_impulse_Ns"] += float(info.get("push_impulse_Ns", 0.0))
            if done:
                self._ends += 1
                if info.get("termination"):
                    self._terminated += 1
                ep = info.get("episode")
                if ep:
                    self._lengths.append(int(ep["l"]))
        return True

    def _on_rollout_end(self) -> None:
        if self._n:
            for k, v in self._sums.items():
                self.logger.record(k, v / self._n)
        if self._ends:
            self.logger.record("walk/termination_rate", self._terminated / self._ends)
        if self._lengths:
            self.logger.record("walk/episode_steps", float(np.mean(self._lengths)))
        self._sums.clear()
        self._n = self._ends = self._terminated = 0
        self._lengths = []
