"""What ``G1WalkEnv`` measures after each step: the observation vector, the reward terms,
the termination and the step's ``info``.

:class:`WalkMeasurements` is a mixin of :class:`~lipgym.envs.walk_env.G1WalkEnv`: its methods
read the env's simulation (``data``, ``controller``, ``command``, ``config``, ``robot``,
``pushes``) and the buffers that ``G1WalkEnv.__init__`` sets up (``_slices``, ``_obs_buf``,
``_rot_buf``, ``_noise_std``, ``_obs_bound``, ``_noise_rng``, the pelvis and leg addresses,
``_last_action``, ``_com_hist``). The observation's layout is
:class:`~lipgym.envs.observation.ObservationLayout`; the reward terms are
:func:`~lipgym.envs.reward.reward_terms`. Positions and velocities are in m and m/s, angles in
rad; "heading frame" is the world frame turned by the reference pelvis yaw.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control.controller import pelvis_tilt
from lipgym.envs.reward import reward_terms

__all__ = ["WalkMeasurements"]


def _rot2(yaw: float, x: float, y: float) -> NDArray[np.float64]:
    """The planar vector (x, y) rotated by ``-yaw``: world → heading frame, (2,)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * x + s * y, -s * x + c * y])


class WalkMeasurements:
    """Observation and reward of :class:`~lipgym.envs.walk_env.G1WalkEnv` (see the module
    docstring for the attributes it reads)."""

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
