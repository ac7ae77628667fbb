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
from lipgym.control.controller import pelvis_tilt
from lipgym.envs.config import ACTION_SIZES, WalkEnvConfig, make_config
from lipgym.envs.observation import ObservationLayout
from lipgym.envs.perturbations import DomainRandomizer, PushSchedule, RoughTerrain
from lipgym.envs.reward import reward_terms
from lipgym.gait import Command
from lipgym.robots import G1, LoadedRobot, load_model, reset_to_crouch

__all__ = ["G1WalkEnv"]

_UNSTABLE = np.array(
    [
        int(mujoco.mjtWarning.mjWARN_BADQACC),
        int(mujoco.mjtWarning.mjWARN_BADQPOS),
        int(mujoco.mjtWarning.mjWARN_BADQVEL),
    ]
)


def _rot2(yaw: float, x: float, y: float) -> NDArray[np.float64]:
    """The planar vector (x, y) rotated by ``-yaw``: world → heading frame, (2,)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * x + s * y, -s * x + c * y])


class G1WalkEnv(gym.Env):
    """Unitree G1 walking on the bounded LIP plan, with a residual action (see module docstring).

    Args:
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        config: a :class:`WalkEnvConfig`; ``**overrides`` change any of its fields.
        robot: a loaded robot to reuse (default: load the G1).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array", "human"], "render_fps": 50}

    def __init__(
        self,
        render_mode: str | None = None,
        config: WalkEnvConfig | None = None,
        robot: LoadedRobot | None = None,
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
        else:
            self.model = copy.deepcopy(self.robot.model)  # the simulation's (randomized) copy
        self.data = mujoco.MjData(self.model)
        self.controller = AnalyticalController(self.robot, cfg.controller)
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
        self._prev_ctrl: NDArray[np.float64] | None = None
        self._started = False
        self._com_hist: collections.deque = collections.deque()
        self._step_offset = np.zeros(2)
        self._step_index = -1
        self._noise_rng = np.random.default_rng(0)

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
        if "command" in options:
            vx, vy, wz = options["command"]
            self.command = Command(float(vx), float(vy), float(wz))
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
        self._prev_ctrl = None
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
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.action_size,):
            raise ValueError(f"action must have shape ({self.action_size},), got {a.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite (got NaN or inf); nothing was applied")
        a = np.clip(a, -1.0, 1.0)
        cfg, model, data, ctl = self.config, self.model, self.data, self.controller
        dt_phys = model.opt.timestep
        zmp_offset = None
        joint = a
        if cfg.action == "plan":
            zmp_offset, _ = self._apply_plan_action(a)
        elif cfg.action == "hybrid":
            joint = a[:12]
            zmp_offset, _ = self._apply_plan_action(a[12:])
        unstable = False
        for _ in range(self.n_ticks):
            out = ctl.step(data, zmp_offset=zmp_offset)
            ctrl = out.ctrl.copy()
            if cfg.prior == "none":
                ctrl[self._leg_act] = self._nominal_leg + cfg.none_action_scale * a
            elif cfg.action != "plan":
                ctrl[self._leg_act] += cfg.residual_scale * joint
            applied = ctrl
            if cfg.perturbation.latency:
                applied = ctrl if self._prev_ctrl is None else self._prev_ctrl
                self._prev_ctrl = ctrl
            data.ctrl[:] = applied
            heading = out.ref.pelvis_yaw
            for _ in range(ctl.substeps):
                f = self.pushes.force_at(ctl.time(data), dt_phys, heading, self.np_random)
                data.xfrc_applied[self.robot.pelvis_id, :2] = f
                mujoco.mj_step(model, data)
            if not math.isfinite(float(data.qpos.sum())):
                unstable = True
                break
        if data.warning.number[_UNSTABLE].any():
            unstable = True
        self._steps += 1
        prev_action = self._last_action
        self._last_action = a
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

    # ------------------------------------------------------------------ observation
    def _observe(self, ref, contacts, com3, vel3) -> NDArray[np.float32]:
        d, sl = self.data, self._slices
        obs = self._obs_buf
        q = d.qpos[self._qadr + 3 : self._qadr + 7]
        rot = self._rot_buf
        mujoco.mju_quat2Mat(rot, q)
        r = rot.reshape(3, 3)
        obs[sl["gravity"]] = -r[2]  # Rᵀ (0, 0, −1)
        obs[sl["base_ang_vel"]] = d.qvel[self._dadr + 3 : self._dadr + 6]
        obs[sl["base_lin_vel"]] = r.T @ d.qvel[self._dadr : self._dadr + 3]
        obs[sl["joint_pos"]] = d.qpos[self._leg_q] - self._nominal_leg
        obs[sl["joint_vel"]] = d.qvel[self._leg_dof]
        obs[sl["last_action"]] = self._last_action
        t = self.controller.time(d)
        plan = self.controller.planner.plan
        phase = 2 * math.pi * plan.stride_phase(t)
        yaw = ref.pelvis_yaw
        c, s = math.cos(yaw), math.sin(yaw)
        om = self.controller.planner.config.omega
        cx, cy, vx, vy = float(com3[0]), float(com3[1]), float(vel3[0]), float(vel3[1])
        rx, ry = ref.com_pos.tolist()
        rvx, rvy = ref.com_vel.tolist()
        dx, dy = ref.dcm.tolist()

        def h(x: float, y: float) -> tuple[float, float]:  # world → heading frame
            return c * x + s * y, -s * x + c * y

        tail = [
            math.sin(phase),
            math.cos(phase),
            float(ref.contact[0]),
            float(ref.contact[1]),
            self.command.vx,
            self.command.vy,
            self.command.yaw_rate,
            *h(cx - rx, cy - ry),
            *h(vx - rvx, vy - rvy),
            *h(cx + vx / om - dx, cy + vy / om - dy),
        ]
        zx, zy = ref.zmp.tolist()
        tail += h(zx - cx, zy - cy)
        for dt in (0.2, 0.4):
            tail += h(plan.zmp[0](t + dt) - cx, plan.zmp[1](t + dt) - cy)
        px, py = float(d.xpos[self.robot.pelvis_id][0]), float(d.xpos[self.robot.pelvis_id][1])
        for fx, fy, fyaw in ref.next_footsteps.tolist():
            tail += h(fx - px, fy - py)
            tail.append((fyaw - yaw + math.pi) % (2 * math.pi) - math.pi)
        mx, my = float(contacts.zmp[0]), float(contacts.zmp[1])
        tail += h(mx - zx, my - zy) if math.isfinite(mx) and math.isfinite(my) else (0.0, 0.0)
        obs[sl["phase"].start :] = tail
        out = obs.copy()
        if self.config.obs_noise > 0:
            out += self._noise_std * self._noise_rng.standard_normal(out.size)
        np.clip(out, -self._obs_bound, self._obs_bound, out=out)
        return out.astype(np.float32)

    # ------------------------------------------------------------------ reward
    def _reward_and_termination(self, ref, contacts, com3, vel3, a, prev_a):
        cfg, d = self.config, self.data
        om = self.controller.planner.config.omega
        com, vel = com3[:2], vel3[:2]
        t = self.controller.time(d)
        self._com_hist.append((t, com.copy(), ref.pelvis_yaw))
        stride = 2 * self.controller.planner.config.step_duration
        while self._com_hist and t - self._com_hist[0][0] > stride:
            self._com_hist.popleft()
        t0, c0, yaw0 = self._com_hist[0]
        yaw = ref.pelvis_yaw
        if t - t0 > 0.5 * stride:
            span = t - t0
            v_avg = _rot2(yaw, (com[0] - c0[0]) / span, (com[1] - c0[1]) / span)
            yaw_rate = ((yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi) / (t - t0)
        else:  # not enough history yet: the plan's own velocity is the reference
            v_avg = _rot2(yaw, *ref.com_vel.tolist())
            yaw_rate = ref.pelvis_yaw_rate
        v_cmd = np.array([self.command.vx, self.command.vy])
        vel_err = math.hypot(*(v_avg - v_cmd), yaw_rate - self.command.yaw_rate)
        tilt, _ = pelvis_tilt(d, self._qadr, self._dadr)
        zm = contacts.zmp
        zmp_err = float(np.hypot(*(zm - ref.zmp))) if np.all(np.isfinite(zm)) else None
        soles = contacts.sole_centre
        foot_errs = [
            float(np.hypot(*(soles[i, :2] - ref.feet[i, :2]))) for i in (0, 1) if ref.contact[i]
        ]
        torque_ratio = np.abs(d.qfrc_actuator[self._leg_dof]) / self._limits
        terms = reward_terms(
            cfg.reward,
            com_err=float(np.hypot(*(com - ref.com_pos))),
            dcm_err=float(np.hypot(*(com + vel / om - ref.dcm))),
            zmp_err=zmp_err,
            foot_errs=foot_errs,
            vel_err=vel_err,
            tilt=float(np.hypot(*tilt)),
            action=a,
            prev_action=prev_a,
            torque_ratio=torque_ratio,
        )
        termination = None
        if d.xpos[self.robot.pelvis_id][2] < cfg.min_pelvis_height:
            termination = "pelvis_height"
        elif float(np.max(np.abs(tilt))) > cfg.max_tilt:
            termination = "tilt"
        elif contacts.non_foot_contact:
            termination = "non_foot_contact"
        push = self.pushes.history[-1] if self.pushes.history else None
        extra = {
            "command": np.array([*v_cmd, self.command.yaw_rate]),
            "com": com3.copy(),
            "com_ref": ref.com_pos.copy(),
            "dcm_error": com + vel / om - ref.dcm,
            "zmp": zm.copy(),
            "zmp_ref": ref.zmp.copy(),
            "phase": ref.phase,
            "velocity_avg": v_avg,
            "torque_ratio_max": float(torque_ratio.max()),
            "push_active": self.pushes.current is not None,
            "push_impulse_Ns": push.delivered if push else 0.0,
            "push_nominal_Ns": push.impulse if push else 0.0,
            "push_count": len(self.pushes.history),
            "time": t,
        }
        return terms, termination, extra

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
