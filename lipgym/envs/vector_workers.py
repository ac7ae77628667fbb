"""The batched vector env spread over worker processes: one batch of robots per CPU.

:class:`G1WalkWorkersVectorEnv` splits its N robots into one contiguous group per worker; each
worker process steps its group as a :class:`~lipgym.envs.vector_env.G1WalkVectorEnv` (the
batched controller, observation and reward, its physics in the worker's own thread) and the
main process only scatters the actions and gathers the results. On a small machine this is
what scales: the controller's batched Python runs on every core at once, where physics threads
in one process share one interpreter lock and one core's caches with it (measured in
docs/benchmarks.md). Robot ``i`` makes exactly the transitions of robot ``i`` of one
:class:`G1WalkVectorEnv` (and of a single env seeded ``seed + i``), tested.

Each worker is pinned to one CPU (round robin over the usable ones, where the platform allows)
and polls its pipe for up to ``spin_s`` before it blocks, so in a rollout it catches the next
action awake. A step's infos cross the pipe packed (:mod:`lipgym.envs.info_pack`: a few arrays
and a schema sent when it changes), which the main process merges into the infos
:func:`merge_infos` would give.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import time
import traceback
from typing import Any, ClassVar

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from lipgym.envs.config import WalkEnvConfig
from lipgym.envs.info_pack import InfoMerger, pack_infos, unpack_infos
from lipgym.envs.vector_args import (
    check_actions,
    episode_limits,
    robot_configs,
    robot_seeds,
    usable_cpus,
)
from lipgym.envs.vector_env import G1WalkVectorEnv
from lipgym.envs.vector_infos import merge_infos

__all__ = ["G1WalkWorkersVectorEnv"]

#: the G1WalkVectorEnv arguments that are not config overrides
_VECTOR_ARGS = ("config", "robot", "max_episode_steps", "num_threads")


def _recv(conn: mp.connection.Connection, spin_s: float) -> Any:
    """``conn.recv()``, polling (yielding the CPU) for up to ``spin_s`` before it blocks."""
    if spin_s > 0.0 and not conn.poll():
        end = time.perf_counter() + spin_s
        while time.perf_counter() < end:
            os.sched_yield()
            if conn.poll():
                break
    return conn.recv()


def _worker(conn, n: int, kwargs: dict, cpu: int | None, spin_s: float, ahead: bool) -> None:
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})
    try:
        env = G1WalkVectorEnv(n, num_threads=1, **kwargs)
    except Exception:  # reported to the main process
        conn.send(("error", traceback.format_exc()))
        conn.close()
        return
    conn.send(("ok", (env.single_observation_space, env.single_action_space, env.metadata)))
    sent = None  # the info schema the main process has
    failed = None  # a first tick run ahead that raised: the next command reports it
    while True:
        try:
            cmd, arg = _recv(conn, spin_s)
        except EOFError:
            break
        if failed is not None and cmd != "close":
            conn.send(("error", failed))
            failed = None
            continue
        try:
            if cmd == "step":
                *out, info = env.step(arg)  # the infos packed: a few arrays to pickle
                packed = pack_infos(info, n)
                if packed is None:
                    out.append(("dict", info))
                else:
                    schema, blocks, objects = packed
                    if schema == sent:
                        schema = None
                    else:
                        sent = schema
                    out.append(("packed", schema, blocks, objects))
            elif cmd == "reset":
                out = env.reset(**arg)
            elif cmd == "render":
                out = env.render()
            elif cmd == "get_attr":
                out = [getattr(e, arg) for e in env.envs]
            elif cmd == "close":
                env.close()
                conn.send(("ok", None))
                break
            else:
                raise ValueError(f"unknown command {cmd!r}")
        except Exception:  # reported to the main process
            conn.send(("error", traceback.format_exc()))
            continue
        conn.send(("ok", out))
        if ahead and cmd in ("step", "reset"):  # while the main process computes the actions
            try:
                env.run_first_tick_ahead()
            except Exception:
                failed = traceback.format_exc()
    conn.close()


class G1WalkWorkersVectorEnv(VectorEnv):
    """N robots of the batched vector env over ``num_workers`` processes (module docstring).

    Args:
        num_envs: number of robots N.
        num_workers: worker processes (default: the usable CPUs), at most N.
        render_mode: ``None`` or ``"rgb_array"``.
        autoreset_mode: as :class:`~lipgym.envs.vector_env.G1WalkVectorEnv`'s.
        start_method: multiprocessing start method (``"fork"``: fast, the workers inherit the
            loaded modules; ``"spawn"`` where fork is unsafe).
        spin_s: how long (s) a worker polls for its next command before it blocks.
        first_tick_ahead: each worker runs the next step's first controller tick while it
            waits for the actions, where they cannot reach it (every robot on the joint
            residual; :meth:`G1WalkVectorEnv.run_first_tick_ahead`): the same transitions,
            sooner where the main process has work of its own between steps (a policy).
            Between steps, ``get_attr`` then sees the controllers one tick ahead, and a reset
            must reset every robot.
        **kwargs: the :class:`G1WalkVectorEnv` arguments (config, overrides,
            ``max_episode_steps``; a config or limit per robot reaches the worker of that
            robot); each worker loads its own robot.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "autoreset_mode": None}

    def __init__(
        self,
        num_envs: int,
        num_workers: int | None = None,
        render_mode: str | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        start_method: str = "fork",
        spin_s: float = 0.002,
        first_tick_ahead: bool = False,
        **kwargs: Any,
    ) -> None:
        if not (isinstance(num_envs, int | np.integer) and num_envs >= 1):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        cpus = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_setaffinity") else None
        if num_workers is None:
            num_workers = usable_cpus()
        if not (isinstance(num_workers, int) and num_workers >= 1):
            raise ValueError(f"num_workers must be an int >= 1, got {num_workers!r}")
        if not 0.0 <= spin_s <= 0.1:
            raise ValueError(f"spin_s must be in [0, 0.1] s, got {spin_s}")
        mode = AutoresetMode(autoreset_mode)
        self.first_tick_ahead = bool(first_tick_ahead)
        self.num_envs = n = int(num_envs)
        self.num_workers = min(num_workers, n)
        self.render_mode = render_mode
        self.autoreset_mode = mode
        groups = [g for g in np.array_split(np.arange(n), self.num_workers) if len(g)]
        self._starts = [int(g[0]) for g in groups]
        self._sizes = [len(g) for g in groups]
        ctx = mp.get_context(start_method)
        wkw = {**kwargs, "render_mode": render_mode, "autoreset_mode": mode}
        per_robot = {}  # a config or a limit per robot: each worker gets its robots'
        if not isinstance(kwargs.get("config"), WalkEnvConfig | None):
            rest = {k: v for k, v in kwargs.items() if k not in _VECTOR_ARGS}
            per_robot["config"] = robot_configs(kwargs["config"], n, **rest)
            wkw = {k: v for k, v in wkw.items() if k not in rest}
        limit = kwargs.get("max_episode_steps")
        if limit is not None and not isinstance(limit, int | np.integer):
            episode_limits(limit, n)  # a bad limit fails here, naming itself
            per_robot["max_episode_steps"] = list(limit)
        self._conns, self._procs = [], []
        for k, size in enumerate(self._sizes):
            parent, child = ctx.Pipe()
            cpu = cpus[k % len(cpus)] if cpus else None
            rows = slice(self._starts[k], self._starts[k] + size)
            args = (child, size, {**wkw, **{key: v[rows] for key, v in per_robot.items()}})
            proc = ctx.Process(
                target=_worker, args=(*args, cpu, spin_s, self.first_tick_ahead), daemon=True
            )
            proc.start()
            child.close()
            self._conns.append(parent)
            self._procs.append(proc)
        self.closed = False
        self._infos = InfoMerger(self._sizes)
        spaces = self._gather()
        obs_space, act_space, meta = spaces[0]
        self.single_observation_space = obs_space
        self.single_action_space = act_space
        self.observation_space = batch_space(obs_space, n)
        self.action_space = batch_space(act_space, n)
        self.metadata = {**meta, "autoreset_mode": mode}
        self.action_size = int(act_space.shape[0])

    def _gather(self, cmd: str | None = None) -> list[Any]:
        out, error = [], None
        for k, conn in enumerate(self._conns):
            try:
                status, value = conn.recv()
            except (EOFError, ConnectionResetError):
                status, value = "error", self._died(k)
            if status == "error":
                error = error or value
            elif cmd == "step" and value[4][0] == "packed" and value[4][1] is not None:
                self._infos.note(k, value[4][1])  # kept even if another worker failed
            out.append(value)
        if error is not None:
            raise RuntimeError(f"a vector env worker failed:\n{error}")
        return out

    def _died(self, k: int) -> str:
        """What to say of worker ``k`` whose pipe broke."""
        first, last = self._starts[k], self._starts[k] + self._sizes[k] - 1
        return f"worker {k} (robots {first}–{last}) exited (code {self._procs[k].exitcode})"

    def _send(self, cmd: str, args: list[Any]) -> list[Any]:
        for k, (conn, arg) in enumerate(zip(self._conns, args, strict=True)):
            try:
                conn.send((cmd, arg))
            except (BrokenPipeError, ConnectionResetError):
                raise RuntimeError(f"a vector env worker failed:\n{self._died(k)}") from None
        return self._gather(cmd)

    def _split(self, x: NDArray) -> list[NDArray]:
        return [x[s : s + m] for s, m in zip(self._starts, self._sizes, strict=True)]

    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """As :meth:`G1WalkVectorEnv.reset`: an int ``seed`` gives robot i ``seed + i``."""
        n = self.num_envs
        seeds = robot_seeds(seed, n)
        options = dict(options or {})
        per_robot = {}
        for key in ("reset_mask", "command"):
            if key in options:
                v = np.asarray(options[key])
                if key == "command" and v.shape == (3,):
                    continue
                if v.shape[:1] != (n,):
                    raise ValueError(f"options[{key!r}] must have {n} rows, got shape {v.shape}")
                if key == "reset_mask" and self.first_tick_ahead and not v.all():
                    raise ValueError(
                        "options['reset_mask'] must select every robot with "
                        "first_tick_ahead=True (the workers' controllers run a tick ahead)"
                    )
                per_robot[key] = self._split(v)
                del options[key]
        args = []
        for k, (s, m) in enumerate(zip(self._starts, self._sizes, strict=True)):
            opts = {**options, **{key: v[k] for key, v in per_robot.items()}}
            args.append({"seed": seeds[s : s + m], "options": opts})
        parts = self._send("reset", args)
        obs = np.concatenate([p[0] for p in parts])
        return obs, merge_infos([p[1] for p in parts], self._starts, n)

    def step(
        self, actions: NDArray
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """As :meth:`G1WalkVectorEnv.step`; every action is checked before any robot steps."""
        a = check_actions(actions, self.num_envs, self.action_size)
        parts = self._send("step", self._split(a))
        obs = np.concatenate([p[0] for p in parts])
        rewards = np.concatenate([p[1] for p in parts])
        terminated = np.concatenate([p[2] for p in parts])
        truncated = np.concatenate([p[3] for p in parts])
        return obs, rewards, terminated, truncated, self._merge_step_infos([p[4] for p in parts])

    def _merge_step_infos(self, parts: list[tuple]) -> dict[str, Any]:
        """The step infos of the groups (each ``("packed", schema or None, blocks, objects)``
        or ``("dict", infos)``) as one vector infos dict."""
        packed = [k for k, p in enumerate(parts) if p[0] == "packed"]
        packs = self._infos.packs([parts[k][1:] for k in packed], packed)
        filled = dict(zip(packed, packs, strict=True))
        if len(packed) == len(parts):
            merged = self._infos.merge(list(filled.values()))
            if merged is not None:
                return merged
        dicts = [
            unpack_infos(filled[k], m) if k in filled else p[1]
            for k, (p, m) in enumerate(zip(parts, self._sizes, strict=True))
        ]
        return merge_infos(dicts, self._starts, self.num_envs)

    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One RGB frame per robot (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            return None
        return tuple(f for part in self._send("render", [None] * len(self._conns)) for f in part)

    def get_attr(self, name: str) -> list[Any]:
        """Attribute ``name`` of every robot's env (picklable values only)."""
        return [v for part in self._send("get_attr", [name] * len(self._conns)) for v in part]

    def close_extras(self, **kwargs: Any) -> None:
        """Close the workers' envs and join them."""
        for conn in self._conns:
            try:
                conn.send(("close", None))
                conn.recv()
            except (BrokenPipeError, EOFError, ConnectionResetError):
                pass
            conn.close()
        for proc in self._procs:
            proc.join(timeout=10)
            if proc.is_alive():
                proc.terminate()
