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

__all__ = ["WalkMeasurements", "observe_batch"]

_TAU = 2 * math.pi


def observe_batch(envs, refs, contacts, com, vel, last_actions=None) -> NDArray[np.float32]:
    """The observations (K, size) float32 of K envs of one config (``envs``, e.g. the robots of
    a vector env), from their plan references ``refs``, contact measurements ``contacts`` (the
    ``zmp`` of each is read), measured CoM ``com`` (K, 3) (m) and its velocity ``vel`` (K, 3)
    (m/s), and the previous actions ``last_actions`` (K, A) (default each env's
    ``_last_action``); each env's observation noise is drawn from its own stream. The layout is
    :class:`~lipgym.envs.observation.ObservationLayout`; every row is what the env observes
    alone, bit for bit."""
    e0 = envs[0]
    k, sl = len(envs), e0._slices
    qa, da = e0._qadr, e0._dadr
    qpos = np.array([e.data.qpos for e in envs])
    qvel = np.array([e.data.qvel for e in envs])
    obs = np.empty((k, e0.layout.size))
    rot = np.empty((k, 9))
    for i in range(k):
        mujoco.mju_quat2Mat(rot[i], qpos[i, qa + 3 : qa + 7])
    r = rot.reshape(k, 3, 3)
    obs[:, sl["gravity"]] = -r[:, 2]  # Rᵀ (0, 0, −1)
    obs[:, sl["base_ang_vel"]] = qvel[:, da + 3 : da + 6]
    lin = obs[:, sl["base_lin_vel"]]
    for i in range(k):
        lin[i] = r[i].T @ qvel[i, da : da + 3]
    obs[:, sl["joint_pos"]] = qpos[:, e0._leg_q] - e0._nominal_leg
    obs[:, sl["joint_vel"]] = qvel[:, e0._leg_dof]
    if last_actions is None:
        last_actions = [e._last_action for e in envs]
    obs[:, sl["last_action"]] = last_actions
    # per env: the plan's phase, ZMP preview and next footsteps at its plan time
    phase = np.empty(k)
    preview = np.empty((k, 4))
    pelvis = np.empty((k, 2))
    pid = e0.robot.pelvis_id
    for i, e in enumerate(envs):
        ctl = e.controller
        t = ctl.time(e.data)
        plan = ctl.planner.plan
        phase[i] = _TAU * plan.stride_phase(t)
        zx, zy = plan.zmp
        preview[i] = (zx(t + 0.2), zy(t + 0.2), zx(t + 0.4), zy(t + 0.4))
        pelvis[i] = e.data.xpos[pid, :2]
    yaw = np.array([ref.pelvis_yaw for ref in refs])
    c, s = np.cos(yaw), np.sin(yaw)

    def h(x: NDArray, y: NDArray) -> tuple[NDArray, NDArray]:  # world → heading frame
        return c * x + s * y, -s * x + c * y

    om = e0.controller.planner.config.omega
    com_ref = np.array([ref.com_pos for ref in refs])
    vel_ref = np.array([ref.com_vel for ref in refs])
    dcm_ref = np.array([ref.dcm for ref in refs])
    zmp_ref = np.array([ref.zmp for ref in refs])
    nxt = np.array([ref.next_footsteps for ref in refs])
    cx, cy, vx, vy = com[:, 0], com[:, 1], vel[:, 0], vel[:, 1]
    zx, zy = zmp_ref[:, 0], zmp_ref[:, 1]
    mzmp = np.array([contact.zmp for contact in contacts])
    mx, my = mzmp[:, 0], mzmp[:, 1]
    seen = np.isfinite(mx) & np.isfinite(my)
    ex, ey = h(mx - zx, my - zy)
    cmd = [(e.command.vx, e.command.vy, e.command.yaw_rate) for e in envs]
    tail = [
        np.sin(phase),
        np.cos(phase),
        *np.array([ref.contact for ref in refs], dtype=float).T,
        *np.array(cmd).T,
        *h(cx - com_ref[:, 0], cy - com_ref[:, 1]),
        *h(vx - vel_ref[:, 0], vy - vel_ref[:, 1]),
        *h(cx + vx / om - dcm_ref[:, 0], cy + vy / om - dcm_ref[:, 1]),
        *h(zx - cx, zy - cy),
        *h(preview[:, 0] - cx, preview[:, 1] - cy),
        *h(preview[:, 2] - cx, preview[:, 3] - cy),
    ]
    for j in (0, 1):
        fx, fy, fyaw = nxt[:, j, 0], nxt[:, j, 1], nxt[:, j, 2]
        tail += h(fx - pelvis[:, 0], fy - pelvis[:, 1])
        tail.append((fyaw - yaw + math.pi) % _TAU - math.pi)
    tail += [np.where(seen, ex, 0.0), np.where(seen, ey, 0.0)]
    obs[:, sl["phase"].start :] = np.stack(tail, axis=1)
    if e0.config.obs_noise > 0:
        for i, e in enumerate(envs):
            obs[i] += e._noise_std * e._noise_rng.standard_normal(obs.shape[1])
    np.clip(obs, -e0._obs_bound, e0._obs_bound, out=obs)
    return obs.astype(np.float32)


def _rot2(yaw: float, x: float, y: float) -> NDArray[np.float64]:
    """The planar vector (x, y) rotated by ``-yaw``: world → heading frame, (2,)."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * x + s * y, -s * x + c * y])


class WalkMeasurements:
    """Observation and reward of :class:`~lipgym.envs.walk_env.G1WalkEnv` (see the module
    docstring for the attributes it reads)."""

    # ------------------------------------------------------------------ observation
    def _observe(self, ref, contacts, com3, vel3) -> NDArray[np.float32]:
        """The observation (float32) of this env's current state: :func:`observe_batch` of
        one."""
        com, vel = np.asarray(com3)[None], np.asarray(vel3)[None]
        return observe_batch([self], [ref], [contacts], com, vel)[0]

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
