"""``lipgym/G1Walk-v0``: residual RL on top of the analytical walking controller.

Each ``step`` (50 Hz by default) runs the analytical controller's ticks (100 Hz) and the physics
(500 Hz). With ``prior="plan"`` and ``action="joint"`` the action is a residual on the 12 leg
joint targets, ``ctrl = ctrl_plan + residual_scale · a``: **a zero action is exactly the
plan-only controller**. With ``action="plan"`` the action is a plan-space residual: a ZMP offset
(heading frame, ``plan_zmp_scale`` per unit) the stabilizer aims at, and an offset of the next
footstep (``plan_step_scale`` per unit) applied through :meth:`GaitPlanner.shift_footstep` and a
C¹ replan, so the CoM reference stays the bounded solution. ``action="hybrid"`` is both: the
first 12 components are the joint residual, the last 4 the plan-space residual. With
``prior="none"`` the action is
the leg joint target around the nominal crouch; the plan still runs for the observation and the
reward.

With ``terrain="rough"`` the simulation's floor is a heightfield (:class:`RoughTerrain`, new bumps
every episode from the env's RNG); the controller still plans on flat ground at z = 0.

The episode's command is sampled from the config's ranges, or given as
``reset(options={"command": (vx, vy, yaw_rate)})`` (m/s, m/s, rad/s; checked against
:data:`~lipgym.envs.command.COMMAND_LIMITS`, and refused where the controller cannot plan it:
:func:`lipgym.gait.cadence.check_plannable`). The observation, reward and termination of a step
are computed by :class:`~lipgym.envs.measure.WalkMeasurements`, a mixin of this env.
"""

from __future__ import annotations

import collections
import copy
import math
import os
import sys
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control import AnalyticalController
from lipgym.envs.command import command_from_option
from lipgym.envs.config import ACTION_SIZES, WalkEnvConfig, make_config
from lipgym.envs.measure import WalkMeasurements
from lipgym.envs.observation import ObservationLayout
from lipgym.envs.perturbations import (
    DomainRandomizer,
    PushSchedule,
    RoughTerrain,
    step_with_forces,
)
from lipgym.gait import Command, check_plannable
from lipgym.robots import G1, LoadedRobot, load_model, reset_to_crouch

__all__ = ["G1WalkEnv"]

_UNSTABLE = np.array(
    [
        int(mujoco.mjtWarning.mjWARN_BADQACC),
        int(mujoco.mjtWarning.mjWARN_BADQPOS),
        int(mujoco.mjtWarning.mjWARN_BADQVEL),
    ]
)


class G1WalkEnv(WalkMeasurements, gym.Env):
    """Unitree G1 walking on the bounded LIP plan, with a residual action (see module docstring).

    Args:
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        config: a :class:`WalkEnvConfig`; ``**overrides`` change any of its fields.
        robot: a loaded robot to reuse (default: load the G1).
        sim_model: the simulation's ``MjModel`` to use as is (flat terrain and no domain
            randomization only: envs that change nothing in their model may share one, as the
            robots of :class:`~lipgym.envs.vector_env.G1WalkVectorEnv` do); default a copy of
            the robot's.
        shared_controller: the analytical controller to use (default a new one of the
            config's): the vector env gives each of its envs its robot of a batched controller.
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        config: WalkEnvConfig | None = None,
        robot: LoadedRobot | None = None,
        sim_model: mujoco.MjModel | None = None,
        shared_controller: AnalyticalController | None = None,
        **overrides: Any,
    ) -> None:
        super().__init__()
        self.config = make_config(config, **overrides)
        cfg = self.config
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": round(1.0 / cfg.control_dt)}
        self.robot = load_model(G1) if robot is None else robot
        self.terrain: RoughTerrain | None = None
        if cfg.perturbation.terrain == "rough":
            self.terrain = RoughTerrain(
                self.robot, cfg.perturbation.rough_amplitude, half_extent=self._terrain_extent()
            )
            self.model = self.terrain.model  # the simulation's (randomized) model
        elif sim_model is not None:
            if cfg.perturbation.randomize:
                raise ValueError("sim_model cannot be shared with domain randomization on")
            self.model = sim_model
        else:
            self.model = copy.deepcopy(self.robot.model)  # the simulation's (randomized) copy
        self.data = mujoco.MjData(self.model)
        controller = shared_controller
        if controller is None:
            controller = AnalyticalController(self.robot, cfg.controller)
        elif controller.config != cfg.controller:
            raise ValueError("shared_controller must have the config's controller settings")
        self.controller = controller
        self.n_ticks = round(cfg.control_dt / cfg.controller.control_dt)
        self.randomizer = DomainRandomizer(self.model, self.robot, cfg.perturbation)
        self.pushes = PushSchedule(cfg.perturbation)
        self.action_size = ACTION_SIZES[cfg.action]
        self.layout = ObservationLayout.for_action(self.action_size)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.action_size,), dtype=np.float32)
        self._obs_bound = self.layout.bounds()
        self.observation_space = gym.spaces.Box(
            -self._obs_bound.astype(np.float32),
            self._obs_bound.astype(np.float32),
            (self.layout.size,),
            dtype=np.float32,
        )
        self._slices = self.layout.slices
        self._obs_buf = np.zeros(self.layout.size)
        self._rot_buf = np.empty(9)
        if list(self._slices)[-8:] != [
            "phase",
            "contact_plan",
            "command",
            "com_error",
            "dcm_error",
            "zmp_preview",
            "next_footsteps",
            "zmp_error",
        ]:
            raise RuntimeError("observation layout changed: update G1WalkEnv._observe")
        self._noise_std = self.layout.noise_std() * cfg.obs_noise
        root = int(self.model.body_jntadr[self.robot.pelvis_id])
        self._qadr = int(self.model.jnt_qposadr[root])
        self._dadr = int(self.model.jnt_dofadr[root])
        self._leg_act = self.robot.leg_actuator_ids
        self._leg_q = self.robot.leg_qpos_adr
        self._leg_dof = self.robot.leg_dof_adr
        self._nominal_leg = self.robot.crouch_qpos[self._leg_q].copy()
        self._limits = np.concatenate([leg.torque_limits for leg in self.robot.legs])
        self._renderer = None
        self._viewer = None
        self._hfield_stale = False
        self.command = Command()
        self._steps = 0
        self._last_action = np.zeros(self.action_size)
        # the ctrl of the last ``latency`` ticks and this one's: the applied ctrl is the oldest
        self._ctrl_hist: collections.deque = collections.deque(maxlen=cfg.perturbation.latency + 1)
        self._started = False
        self._com_hist: collections.deque = collections.deque()
        self._step_offset = np.zeros(2)
        self._step_index = -1
        self._noise_rng = np.random.default_rng(0)
        self._action = np.zeros(self.action_size)
        self._joint = self._action
        self._zmp_offset: NDArray[np.float64] | None = None
        self._forces: list[tuple[float, ...]] = []
        self._unstable = False

    def _terrain_extent(self) -> float:
        """Half size (m) of the rough terrain: the farthest an episode can walk, plus margin."""
        cfg = self.config
        speed = max(abs(v) for v in (*cfg.vx_range, *cfg.vy_range))
        return float(min(max(speed * cfg.max_episode_steps * cfg.control_dt + 3.0, 5.0), 30.0))

    # ------------------------------------------------------------------ reset
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        cfg, rng = self.config, self.np_random
        options = options or {}
        if "command" in options:  # checked: 3 finite values within COMMAND_LIMITS, plannable
            command = command_from_option(options["command"])
            check_plannable(command, cfg.controller.gait, 'options["command"]')
            self.command = command
        else:
            self.command = Command(
                float(rng.uniform(*cfg.vx_range)),
                float(rng.uniform(*cfg.vy_range)),
                float(rng.uniform(*cfg.yaw_rate_range)),
            )
        if self.terrain is not None:
            self.terrain.regenerate(rng)
            self._hfield_stale = self._renderer is not None
        dr = self.randomizer.apply(rng)
        mujoco.mj_resetData(self.model, self.data)
        reset_to_crouch(self.model, self.data, self.robot, rng=rng, noise=cfg.init_noise)
        self.data.ctrl[:] = self.robot.crouch_ctrl
        for _ in range(round(cfg.settle_time / self.model.opt.timestep)):
            mujoco.mj_step(self.model, self.data)
        self.controller.reset(self.data, self.command)
        # the controller's reset ran mj_forward with the *nominal* model on the sim's data:
        # recompute the derived quantities (contacts, CoM, floor pose) with the sim's model, as
        # every mj_step does, so the first observation sees the same world as the later ones
        mujoco.mj_forward(self.model, self.data)
        self.pushes.reset(rng, 0.0)
        # observation noise has its own stream (seeded from the episode's): the pushes and
        # randomization of a seed do not depend on how many observation values were drawn
        self._noise_rng = np.random.default_rng(int(rng.integers(2**63)))
        self._steps = 0
        self._last_action = np.zeros(self.action_size)
        self._ctrl_hist.clear()
        self._com_hist.clear()
        self._step_offset = np.zeros(2)
        self._step_index = -1
        obs = self._observe(*self.controller.observe(self.data))
        self._started = True
        info = {"command": np.array([self.command.vx, self.command.vy, self.command.yaw_rate])}
        info["randomization"] = dr
        return obs, info

    # ------------------------------------------------------------------ step
    def step(
        self, action: NDArray[np.float32]
    ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        self._start_step(action)
        for _ in range(self.n_ticks):
            self._control_tick()
            self._physics_tick()
            if self._unstable:
                break
        return self._finish_step()

    # The step in phases, so that :class:`~lipgym.envs.vector_env.G1WalkVectorEnv` runs the same
    # code for each of its robots with the physics of all of them in parallel threads:
    # ``_start_step`` (the action), then per controller tick ``_control_tick`` (controller,
    # residual, actuator controls, the substeps' push forces) and ``_physics_tick`` (the
    # substeps; touches only this env's ``data``, so it may run in a worker thread), then
    # ``_finish_step`` (observation, reward, termination).

    def _check_action(self, action: NDArray) -> NDArray[np.float64]:
        """``action`` as a finite (action_size,) float64 array clipped to [−1, 1] (a clear
        ValueError otherwise; nothing is applied)."""
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.action_size,):
            raise ValueError(f"action must have shape ({self.action_size},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite (got NaN or inf); nothing was applied")
        return np.clip(a, -1.0, 1.0)

    def _start_step(self, action: NDArray) -> None:
        """Check the action and apply its plan-space part (``action="plan"``/``"hybrid"``)."""
        a = self._check_action(action)
        zmp_offset = None
        joint = a
        if self.config.action == "plan":
            zmp_offset, _ = self._apply_plan_action(a)
        elif self.config.action == "hybrid":
            joint = a[:12]
            zmp_offset, _ = self._apply_plan_action(a[12:])
        self._action, self._joint, self._zmp_offset = a, joint, zmp_offset
        self._unstable = False

    def _control_tick(self) -> None:
        """One controller tick: the actuator controls into ``data.ctrl`` and the pelvis push
        force of each of the tick's physics substeps into ``self._forces``."""
        out = self.controller.step(self.data, zmp_offset=self._zmp_offset)
        self._apply_control(out.ctrl, out.ref.pelvis_yaw)

    def _apply_control(self, ctrl_plan: NDArray[np.float64], heading: float) -> None:
        """The controller's tick output ``ctrl_plan`` (nu,) with the residual into
        ``data.ctrl``, ``perturbation.latency`` ticks late (the episode's first ctrl until
        then); the push force of each substep of the tick (``heading``: the plan's pelvis yaw,
        rad) into ``self._forces``."""
        cfg, data, ctl = self.config, self.data, self.controller
        ctrl = ctrl_plan.copy()
        if cfg.prior == "none":
            ctrl[self._leg_act] = self._nominal_leg + cfg.none_action_scale * self._action
        elif cfg.action != "plan":
            ctrl[self._leg_act] += cfg.residual_scale * self._joint
        applied = ctrl
        if cfg.perturbation.latency:  # tick k applies the ctrl of tick max(0, k − latency)
            self._ctrl_hist.append(ctrl)
            applied = self._ctrl_hist[0]
        data.ctrl[:] = applied
        # the push schedule sees each substep's start time as the simulation will have it
        # (MuJoCo advances data.time by one timestep per mj_step)
        dt, t0, t = self.model.opt.timestep, ctl.t0, float(data.time)
        times = []
        for _ in range(ctl.substeps):
            times.append(t - t0)
            t += dt
        self._forces = self.pushes.forces(times, dt, heading, self.np_random)

    def _physics_tick(self) -> None:
        """The tick's physics substeps with their push forces (runs of equal forces in one
        ``mj_step`` call, which releases the GIL); flags the env unstable on a non-finite state."""
        data = self.data
        step_with_forces(self.model, data, self.robot.pelvis_id, self._forces)
        if not math.isfinite(float(data.qpos.sum())):
            self._unstable = True

    def _is_unstable(self) -> bool:
        """Whether the step just simulated went unstable (a non-finite state, or MuJoCo's
        bad-acceleration/position/velocity warnings)."""
        return self._unstable or bool(self.data.warning.number[_UNSTABLE].any())

    def _advance(self) -> NDArray[np.float64]:
        """Count the step just simulated and make its action the last one; returns the action
        before it."""
        self._steps += 1
        prev_action = self._last_action
        self._last_action = self._action
        return prev_action

    def _finish_step(self) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Observation, reward, termination and info of the step just simulated."""
        cfg, data, ctl = self.config, self.data, self.controller
        a = self._action
        unstable = self._is_unstable()
        prev_action = self._advance()
        if unstable:
            obs = np.zeros(self.layout.size, dtype=np.float32)
            info = {"termination": "unstable", "reward_terms": {}}
            return obs, 0.0, True, False, info
        observed = ctl.observe(data)
        obs = self._observe(*observed)
        terms, termination, extra = self._reward_and_termination(*observed, a, prev_action)
        reward = float(sum(terms.values()))
        terminated = termination is not None
        truncated = (not terminated) and self._steps >= cfg.max_episode_steps
        info = {"reward_terms": terms, "termination": termination, **extra}
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def _apply_plan_action(self, a: NDArray[np.float64]) -> tuple[NDArray[np.float64], bool]:
        """Plan-space residual ``a`` (4,): ZMP offset (returned) and next-footstep offset
        (applied)."""
        cfg, ctl = self.config, self.controller
        t = ctl.time(self.data)
        planner = ctl.planner
        yaw = planner.reference(t).pelvis_yaw
        c, s = math.cos(yaw), math.sin(yaw)
        zx, zy = cfg.plan_zmp_scale * a[0], cfg.plan_zmp_scale * a[1]
        zmp_offset = np.array([c * zx - s * zy, s * zx + c * zy])
        plan = planner.plan
        idx = next(
            (i for i in range(2, len(plan.placements) - 1) if plan.t_land[i] > t + 0.05), None
        )
        moved = False
        if idx is not None:
            gidx = plan.first_index + idx
            if gidx != self._step_index:
                self._step_index, self._step_offset = gidx, np.zeros(2)
            sx, sy = cfg.plan_step_scale * a[2], cfg.plan_step_scale * a[3]
            target = np.array([c * sx - s * sy, s * sx + c * sy])
            delta = target - self._step_offset
            if np.hypot(*delta) > 1e-4:
                planner.shift_footstep(idx, float(delta[0]), float(delta[1]), t)
                planner.replan(t)  # from the reference state: C¹, bounded
                self._step_offset = target
                moved = True
        return zmp_offset, moved

    # ------------------------------------------------------------------ rendering
    def render(self) -> NDArray[np.uint8] | None:
        if self.render_mode == "rgb_array":
            if self._renderer is None:
                from lipgym.render import TrackingRenderer

                self._renderer = TrackingRenderer(self.robot, model=self.model)
                self._hfield_stale = False
            if self._hfield_stale:
                self._upload_hfield()
            return self._renderer.render(self.data)
        if self.render_mode == "human":
            if self._viewer is None:
                if sys.platform.startswith("linux") and not (
                    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                ):  # GLFW would abort the whole interpreter
                    raise RuntimeError('render_mode="human" needs a display (none is set)')
                import mujoco.viewer

                self._viewer = mujoco.viewer.launch_passive(self.model, self.data)
            self._viewer.sync()
        return None

    def _upload_hfield(self) -> None:
        """Send the new heightfield to the renderer's GPU context (else: a new renderer)."""
        r = self._renderer.renderer
        ctx, gl = getattr(r, "_mjr_context", None), getattr(r, "_gl_context", None)
        if ctx is not None and self.terrain is not None:
            if gl is not None:
                gl.make_current()
            mujoco.mjr_uploadHField(self.model, ctx, self.terrain.hfield_id)
        else:
            from lipgym.render import TrackingRenderer

            self._renderer.close()
            self._renderer = TrackingRenderer(self.robot, model=self.model)
        self._hfield_stale = False

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._viewer is not None:
            self._viewer.close()
            self._viewer = None
        self._hfield_stale = False
