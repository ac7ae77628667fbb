"""``gym.make_vec("lipgym/G1Walk-v0", num_envs=N, vectorization_mode="vector_entry_point")``:
N walking robots stepped in one process.

:class:`G1WalkVectorEnv` holds N :class:`~lipgym.envs.walk_env.G1WalkEnv` (sharing one loaded
robot) whose controllers are the robots of one
:class:`~lipgym.control.batch_controller.BatchAnalyticalController`. A step runs the envs'
own phases (``_start_step``; per controller tick the batched controller, then each env's
``_apply_control`` and ``_physics_tick``; then the batched :func:`observe_batch` and
:func:`reward_batch`), so robot ``i`` of ``reset(seed=s)`` makes exactly the transitions of a
single env reset with seed ``s + i`` (bit for bit, tested). The physics substeps run on
``num_threads`` threads (``mj_step`` releases the GIL). Every action is checked before any
robot is stepped: a NaN or infinite action raises a ``ValueError`` naming the robot.

Autoreset follows Gymnasium's modes (``autoreset_mode``): ``"NextStep"`` (the default, as
``SyncVectorEnv``: the step after an episode ended resets that robot and returns its first
observation with a zero reward), ``"SameStep"`` (the robot is reset in the step that ended its
episode; ``info["final_obs"]`` and ``info["final_info"]`` hold what the episode ended with) and
``"Disabled"`` (``reset(options={"reset_mask": mask})`` resets the robots of a boolean mask;
a robot whose episode ended is not stepped again until then: its later steps return its final
observation, a zero reward and the flags it ended with, and no info).

The robots may differ in their perturbations and episode lengths (``config`` a list of N
configs, ``max_episode_steps`` a list of N limits): an evaluation runs one episode of each of
several push draws at once. Everything else, the controller first, is one config for all.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from lipgym.control import AnalyticalController
from lipgym.control.batch_controller import BatchAnalyticalController
from lipgym.envs.config import WalkEnvConfig
from lipgym.envs.measure import observe_batch, reward_batch
from lipgym.envs.vector_args import (
    check_actions,
    episode_limits,
    physics_threads,
    robot_configs,
    robot_seeds,
)
from lipgym.envs.vector_infos import put_rows, select_rows
from lipgym.envs.walk_env import G1WalkEnv
from lipgym.robots import G1, LoadedRobot, load_model

__all__ = ["ContactRow", "G1WalkVectorEnv"]


@dataclasses.dataclass(frozen=True)
class _TickAhead:
    """A first tick run ahead (:meth:`G1WalkVectorEnv.run_first_tick_ahead`): the robots it
    ticked (N flags), their controls (N, nu) and plan pelvis yaws (rad, N)."""

    act: list[bool]
    ctrl: NDArray[np.float64]
    yaw: list[float]


class ContactRow:
    """One robot's row of a :class:`~lipgym.control.sensors.BatchContactMeasurement`: the
    fields the env's observation and reward read (views)."""

    __slots__ = ("non_foot_contact", "sole_centre", "zmp")

    def __init__(self, batch, row: int) -> None:
        self.zmp = batch.zmp[row]
        self.sole_centre = batch.sole_centre[row]
        self.non_foot_contact = bool(batch.non_foot_contact[row])


class G1WalkVectorEnv(VectorEnv):
    """N robots of :class:`~lipgym.envs.walk_env.G1WalkEnv` in one process (module docstring).

    Args:
        num_envs: number of robots N (>= 1).
        render_mode: ``None`` or ``"rgb_array"`` (``render()`` returns one frame per robot).
        config: a :class:`WalkEnvConfig`, or one per robot (they may differ only in
            ``perturbation`` and ``max_episode_steps``, :func:`robot_configs`);
            ``**overrides`` change any of its fields, as for ``gym.make``.
        robot: a loaded robot to share (default: load the G1).
        autoreset_mode: ``"NextStep"``, ``"SameStep"`` or ``"Disabled"`` (or the
            :class:`gymnasium.vector.AutoresetMode`).
        num_threads: threads stepping the physics (default: the usable CPUs); 1 steps it in
            the calling thread.
        max_episode_steps: truncate episodes after this many steps, as the ``TimeLimit``
            wrapper that ``gym.make(..., max_episode_steps=...)`` adds to a single env (the
            config's ``max_episode_steps``, which also sizes the rough terrain, stays); one
            limit, or one per robot (``None``: none).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "autoreset_mode": None}

    def __init__(
        self,
        num_envs: int,
        render_mode: str | None = None,
        config: WalkEnvConfig | Sequence[WalkEnvConfig] | None = None,
        robot: LoadedRobot | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        num_threads: int | None = None,
        max_episode_steps: int | Sequence[int | None] | None = None,
        **overrides: Any,
    ) -> None:
        if not (isinstance(num_envs, int | np.integer) and num_envs >= 1):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f'render_mode must be None or "rgb_array", got {render_mode!r}')
        mode = AutoresetMode(autoreset_mode)
        n = self.num_envs = int(num_envs)
        self._limits = episode_limits(max_episode_steps, n)
        self.max_episode_steps = max_episode_steps
        self.configs = robot_configs(config, n, **overrides)
        self.config = self.configs[0]
        self.render_mode = render_mode
        self.robot = load_model(G1) if robot is None else robot
        # robots whose model never changes share one copy (the G1's buffer is ~80 MB)
        shared = None
        perts = [c.perturbation for c in self.configs]
        if all(not p.randomize and p.terrain == "flat" for p in perts):
            shared = copy.deepcopy(self.robot.model)
        self.num_threads = physics_threads(num_threads, n)
        # the physics threads' shares of the robots
        self._chunks = [
            c.tolist() for c in np.array_split(np.arange(n), self.num_threads) if len(c)
        ]
        self._batch = BatchAnalyticalController(self.robot, self.config.controller, n)
        self.envs = [
            G1WalkEnv(
                render_mode=render_mode,
                config=cfg,
                robot=self.robot,
                sim_model=shared,
                shared_controller=AnalyticalController(self.robot, batch=self._batch, index=i),
            )
            for i, cfg in enumerate(self.configs)
        ]
        self._config_limits = np.array([c.max_episode_steps for c in self.configs])
        nominal = self.robot.model  # what the controller measures with, as the single env's
        self._models = [nominal] * n
        self._datas = [env.data for env in self.envs]
        first = self.envs[0]
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.metadata = {**self.metadata, "autoreset_mode": mode, "render_fps": 50}
        self.metadata["render_fps"] = first.metadata["render_fps"]
        self.autoreset_mode = mode
        self.n_ticks = first.n_ticks
        self.action_size = first.action_size
        self._pool = (
            ThreadPoolExecutor(self.num_threads, thread_name_prefix="lipgym-physics")
            if self.num_threads > 1
            else None
        )
        self._autoreset = np.zeros(n, dtype=bool)
        self._obs = np.zeros((n, *self.single_observation_space.shape), dtype=np.float32)
        self._rewards = np.zeros(n)
        self._terminated = np.zeros(n, dtype=bool)
        self._truncated = np.zeros(n, dtype=bool)
        self._ended = np.zeros(n, dtype=bool)  # Disabled mode: episode over, not reset yet
        self._started = False
        # the next step's first tick, run ahead (run_first_tick_ahead): only where the actions
        # cannot reach it, every robot on the joint residual (added after the tick)
        self._ahead: _TickAhead | None = None
        self._ahead_allowed = all(c.action == "joint" for c in self.configs)

    # ------------------------------------------------------------------ reset
    def reset(
        self,
        *,
        seed: int | list[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        """Reset every robot (or, with ``options["reset_mask"]``, those of the mask).

        ``seed``: an int (robot i gets ``seed + i``), one seed per robot, or ``None``.
        ``options``: as for the single env; ``options["command"]`` is one ``(vx, vy, yaw_rate)``
        for every robot or an (N, 3) array of them.
        """
        n = self.num_envs
        seeds = robot_seeds(seed, n)
        options = dict(options or {})
        mask = options.pop("reset_mask", None)
        if mask is None:
            mask = np.ones(n, dtype=bool)
        else:
            mask = np.asarray(mask)
            if mask.shape != (n,) or mask.dtype != np.bool_:
                raise ValueError(f"options['reset_mask'] must be a bool array of shape ({n},)")
        if not self._started and not mask.all():
            raise RuntimeError("the first reset() must reset every robot (no reset_mask)")
        if self._ahead is not None and not mask.all():
            raise ValueError(
                "options['reset_mask'] must select every robot after run_first_tick_ahead(): "
                "its tick advanced every robot's controller (step first)"
            )
        commands = self._commands(options.pop("command", None))
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask):
            opts = dict(options)
            if commands is not None:
                opts["command"] = tuple(commands[i])
            self._obs[i], info = self.envs[i].reset(seed=seeds[i], options=opts or None)
            infos = self._add_info(infos, info, int(i))
        self._autoreset[mask] = False
        self._ended[mask] = False
        self._started = True
        self._ahead = None  # every robot was reset (checked above)
        return self._obs.copy(), infos

    def _commands(self, command: Any) -> NDArray[np.float64] | None:
        if command is None:
            return None
        c = np.asarray(command, dtype=float)
        if c.shape == (3,):
            return np.tile(c, (self.num_envs, 1))
        if c.shape != (self.num_envs, 3):
            raise ValueError(
                f"options['command'] must be (vx, vy, yaw_rate) or an array of shape "
                f"({self.num_envs}, 3), got shape {c.shape}"
            )
        return c

    # ------------------------------------------------------------------ step
    def _control(self, active: NDArray[np.bool_]) -> None:
        """A controller tick of the robots that are stepping and still stable."""
        envs = self.envs
        act = [bool(active[i]) and not env._unstable for i, env in enumerate(envs)]
        if not any(act):
            return
        offsets = [env._zmp_offset for env in envs]
        zmp = None
        if any(o is not None for o in offsets):
            zmp = np.array([np.zeros(2) if o is None else o for o in offsets])
        self._apply_controls(act, *self._tick_controls(act, zmp))

    def _tick_controls(
        self, act: list[bool], zmp: NDArray[np.float64] | None
    ) -> tuple[NDArray[np.float64], list[float]]:
        """The batched controller's tick of the robots ``act`` (ZMP offsets ``zmp`` (N, 2) m, or
        None): their controls (N, nu) and plan pelvis yaws (rad)."""
        out = self._batch.step(self._models, self._datas, zmp, None if all(act) else np.array(act))
        return out.ctrl, out.ref["pelvis_yaw"].tolist()

    def _apply_controls(self, act: list[bool], ctrl: NDArray[np.float64], yaw: list[float]) -> None:
        """A tick's controls into the robots ``act`` (each env's ``_apply_control``)."""
        for i, env in enumerate(self.envs):
            if act[i]:
                env._apply_control(ctrl[i], yaw[i])

    def _stepping(self) -> NDArray[np.bool_]:
        """The robots the next :meth:`step` steps: all but those it resets first
        (``"NextStep"``) or that ended (``"Disabled"``)."""
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return ~self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED:
            return ~self._ended
        return np.ones(self.num_envs, dtype=bool)

    def run_first_tick_ahead(self) -> bool:
        """Run the next step's first controller tick now, before its actions are known, and
        keep its output for :meth:`step`; True if it ran.

        It runs only where the actions cannot reach that tick: every robot on the joint
        residual (``action="joint"``), which is added to the tick's controls after it. A
        worker process runs it while the main process computes the actions. Until the step,
        the robots' controllers stand one tick ahead of their physics, so a reset in between
        must reset every robot (a ``reset_mask`` of some raises ``ValueError``). The
        transitions are the same, bit for bit (tested).
        """
        if not self._started or self._ahead is not None or not self._ahead_allowed:
            return False
        # the tick _control will run: every stepping robot (the step clears its instability
        # flag first), no ZMP offsets (none on the joint residual)
        act = self._stepping().tolist()
        if not any(act):
            return False
        self._ahead = _TickAhead(act, *self._tick_controls(act, None))
        return True

    def _control_ahead(self, ahead: _TickAhead, active: NDArray[np.bool_]) -> None:
        """:meth:`_control` of the first tick, from the tick run ahead."""
        if ahead.act != active.tolist():
            raise RuntimeError("the robots stepping changed since the tick run ahead")
        self._apply_controls(ahead.act, ahead.ctrl, ahead.yaw)

    def _finish(self, active: NDArray[np.bool_], infos: dict[str, Any]) -> None:
        """Observation, reward, termination and info of the stepping robots: the stable ones
        measured, observed and rewarded in one batch (the single env's functions), the unstable
        ones as the single env ends them."""
        envs = self.envs
        stable = []
        for i in np.flatnonzero(active).tolist():
            if envs[i]._is_unstable():
                obs, r, term, trunc, info = envs[i]._finish_step()
                self._obs[i], self._rewards[i] = obs, r
                self._terminated[i], self._truncated[i] = term, trunc
                infos = self._add_info(infos, info, i)
            else:
                stable.append(i)
        if not stable:
            return
        sub = [envs[i] for i in stable]
        actions = [e._action for e in sub]
        prevs = [e._advance() for e in sub]
        refs, contacts, com, com_vel = self._batch.observe(
            stable, [self._models[i] for i in stable], [self._datas[i] for i in stable]
        )
        seen = [ContactRow(contacts, row) for row in range(len(stable))]
        self._obs[stable] = observe_batch(sub, refs, seen, com, com_vel, actions)
        terms, reward, terminations, extra = reward_batch(
            sub, refs, seen, com, com_vel, actions, prevs
        )
        terminated = np.array([t is not None for t in terminations])
        steps = np.array([e._steps for e in sub])
        self._rewards[stable] = reward
        self._terminated[stable] = terminated
        self._truncated[stable] = ~terminated & (steps >= self._config_limits[stable])
        put_rows(infos, "reward_terms", stable, terms, self.num_envs)
        put_rows(infos, "termination", stable, terminations, self.num_envs)
        for key, value in extra.items():
            put_rows(infos, key, stable, value, self.num_envs)

    def _physics(self, index: list[int], active: NDArray[np.bool_]) -> None:
        """The physics substeps of the robots ``index`` that are stepping and still stable."""
        envs = self.envs
        for i in index:
            if active[i] and not envs[i]._unstable:
                envs[i]._physics_tick()

    def step(
        self, actions: NDArray
    ) -> tuple[
        NDArray[np.float32], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict
    ]:
        """Step every robot with its row of ``actions`` (N, action_size)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = check_actions(actions, self.num_envs, self.action_size)
        n = self.num_envs
        active = self._stepping()
        # "NextStep": the robots this step resets instead of stepping
        resetting = ~active if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        stepping = np.flatnonzero(active).tolist()
        envs = self.envs
        for i in stepping:
            envs[i]._start_step(a[i])
        ahead, self._ahead = self._ahead, None
        for tick in range(self.n_ticks):
            if tick == 0 and ahead is not None:
                self._control_ahead(ahead, active)
            else:
                self._control(active)
            if self._pool is None:
                self._physics(stepping, active)
            else:
                jobs = [self._pool.submit(self._physics, c, active) for c in self._chunks]
                for job in jobs:
                    job.result()
        infos: dict[str, Any] = {}
        rewards, terminated, truncated = self._rewards, self._terminated, self._truncated
        self._finish(active, infos)
        if self.max_episode_steps is not None:  # as gym.make's TimeLimit wrapper
            steps = np.array([e._steps for e in envs])
            truncated |= active & (steps >= self._limits)
        if self.autoreset_mode == AutoresetMode.DISABLED:
            rewards[self._ended] = 0.0
            self._ended |= terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            done = active & (terminated | truncated)
            if done.any():
                final = select_rows(infos, done)
                for key in [k for k in infos if not k.startswith("_")]:
                    infos[f"_{key}"] = infos[f"_{key}"] & ~done
                final_obs = np.full(n, None, dtype=object)
                for i in np.flatnonzero(done):
                    final_obs[i] = self._obs[i].copy()
                    self._obs[i], reset_info = envs[i].reset()
                    infos = self._add_info(infos, reset_info, int(i))
                infos["final_obs"], infos["_final_obs"] = final_obs, done.copy()
                infos["final_info"], infos["_final_info"] = final, done.copy()
        if resetting is not None:
            for i in np.flatnonzero(resetting):
                self._obs[i], info = envs[i].reset()
                rewards[i], terminated[i], truncated[i] = 0.0, False, False
                infos = self._add_info(infos, info, int(i))
            self._autoreset = terminated | truncated
        return (
            self._obs.copy(),
            rewards.copy(),
            terminated.copy(),
            truncated.copy(),
            infos,
        )

    # ------------------------------------------------------------------ misc
    def render(self) -> tuple[NDArray[np.uint8], ...] | None:
        """One RGB frame per robot (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() without a render_mode does nothing")
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        """Stop the physics threads and close every robot's env (renderers)."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None
        for env in self.envs:
            env.close()
