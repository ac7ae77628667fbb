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

from lipgym.control.batch_controller import pelvis_tilt_batch
from lipgym.envs.reward import TERMS, reward_terms

__all__ = ["WalkMeasurements", "observe_batch", "reward_batch"]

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
    om = e0.controller.planner.config.omega
    com_ref = np.array([ref.com_pos for ref in refs])
    vel_ref = np.array([ref.com_vel for ref in refs])
    dcm_ref = np.array([ref.dcm for ref in refs])
    zmp_ref = np.array([ref.zmp for ref in refs])
    nxt = np.array([ref.next_footsteps for ref in refs])
    mzmp = np.array([contact.zmp for contact in contacts])
    cx, cy = com[:, :1], com[:, 1:2]
    # the planar vectors the observation holds in the heading frame, (K, 9) per axis: CoM,
    # CoM velocity and DCM errors, ZMP now, +0.2 s, +0.4 s from the CoM, the next two
    # footsteps from the pelvis, the measured ZMP error
    xs = np.concatenate(
        [
            com[:, :1] - com_ref[:, :1],
            vel[:, :1] - vel_ref[:, :1],
            cx + vel[:, :1] / om - dcm_ref[:, :1],
            zmp_ref[:, :1] - cx,
            preview[:, 0:1] - cx,
            preview[:, 2:3] - cx,
            nxt[:, :, 0] - pelvis[:, :1],
            mzmp[:, :1] - zmp_ref[:, :1],
        ],
        axis=1,
    )
    ys = np.concatenate(
        [
            com[:, 1:2] - com_ref[:, 1:],
            vel[:, 1:2] - vel_ref[:, 1:],
            cy + vel[:, 1:2] / om - dcm_ref[:, 1:],
            zmp_ref[:, 1:] - cy,
            preview[:, 1:2] - cy,
            preview[:, 3:4] - cy,
            nxt[:, :, 1] - pelvis[:, 1:],
            mzmp[:, 1:] - zmp_ref[:, 1:],
        ],
        axis=1,
    )
    c, s = np.cos(yaw)[:, None], np.sin(yaw)[:, None]
    hx, hy = c * xs + s * ys, -s * xs + c * ys  # world → heading frame
    seen = np.isfinite(mzmp).all(axis=1)
    hx[:, 8] = np.where(seen, hx[:, 8], 0.0)
    hy[:, 8] = np.where(seen, hy[:, 8], 0.0)
    tail = obs[:, sl["phase"].start :]
    tail[:, 0], tail[:, 1] = np.sin(phase), np.cos(phase)
    tail[:, 2:4] = [ref.contact for ref in refs]
    tail[:, 4:7] = [(e.command.vx, e.command.vy, e.command.yaw_rate) for e in envs]
    tail[:, 7:19:2], tail[:, 8:19:2] = hx[:, :6], hy[:, :6]
    tail[:, 19:25:3], tail[:, 20:25:3] = hx[:, 6:8], hy[:, 6:8]
    tail[:, 21:25:3] = (nxt[:, :, 2] - yaw[:, None] + math.pi) % _TAU - math.pi
    tail[:, 25], tail[:, 26] = hx[:, 8], hy[:, 8]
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
        """The weighted reward terms (floats), the termination (or None) and the step's info
        entries of this env: :func:`reward_batch` of one."""
        com, vel = np.asarray(com3)[None], np.asarray(vel3)[None]
        terms, _, (termination,), extra = reward_batch(
            [self], [ref], [contacts], com, vel, [a], [prev_a]
        )
        return (
            {k: float(v[0]) for k, v in terms.items()},
            termination,
            {k: _row(v) for k, v in extra.items()},
        )


def _row(v):
    """Row 0 of a batched info entry, as the single env reports it."""
    x = v[0]
    return x.item() if isinstance(x, np.generic) else x


def reward_batch(envs, refs, contacts, com3, vel3, actions, prev_actions):
    """Reward terms, reward, terminations and info entries of K envs of one config after their
    step (arguments as :func:`observe_batch`, and each env's action and previous action
    (A,)); updates each env's CoM history.

    Returns ``(terms, reward, terminations, extra)``: the weighted terms (a dict of (K,)
    arrays, :data:`~lipgym.envs.reward.TERMS` order), their sum (K,), a list of K
    terminations (``None``, ``"pelvis_height"``, ``"tilt"``, ``"non_foot_contact"``) and the info
    entries (a dict of (K, ...) arrays, or lists). Every row is the env's alone, bit for bit.
    """
    e0 = envs[0]
    k, cfg = len(envs), e0.config
    om = e0.controller.planner.config.omega
    stride = 2 * e0.controller.planner.config.step_duration
    com, vel = com3[:, :2], vel3[:, :2]
    v_avg = np.empty((k, 2))
    vel_err = np.empty(k)
    times = np.empty(k)
    cmd = np.empty((k, 3))
    for i, (e, ref) in enumerate(zip(envs, refs, strict=True)):
        t = times[i] = e.controller.time(e.data)
        hist = e._com_hist
        hist.append((t, com[i].copy(), ref.pelvis_yaw))
        while hist and t - hist[0][0] > stride:
            hist.popleft()
        t0, c0, yaw0 = hist[0]
        yaw = ref.pelvis_yaw
        if t - t0 > 0.5 * stride:
            span = t - t0
            v = v_avg[i] = _rot2(yaw, (com[i, 0] - c0[0]) / span, (com[i, 1] - c0[1]) / span)
            yaw_rate = ((yaw - yaw0 + math.pi) % (2 * math.pi) - math.pi) / (t - t0)
        else:  # not enough history yet: the plan's own velocity is the reference
            v = v_avg[i] = _rot2(yaw, *ref.com_vel.tolist())
            yaw_rate = ref.pelvis_yaw_rate
        c = e.command
        cmd[i] = (c.vx, c.vy, c.yaw_rate)
        vel_err[i] = math.hypot(v[0] - c.vx, v[1] - c.vy, yaw_rate - c.yaw_rate)
    tilt, _ = pelvis_tilt_batch([e.data for e in envs], e0._qadr, e0._dadr)
    zm = np.array([c.zmp for c in contacts])
    zmp_ref = np.array([ref.zmp for ref in refs])
    seen = np.isfinite(zm).all(axis=1)
    soles = np.array([c.sole_centre for c in contacts])[:, :, :2]
    feet = np.array([ref.feet for ref in refs])[:, :, :2]
    contact = np.array([ref.contact for ref in refs])
    torque_ratio = np.array([np.abs(e.data.qfrc_actuator[e0._leg_dof]) for e in envs]) / e0._limits
    com_ref = np.array([ref.com_pos for ref in refs])
    dcm_err = com + vel / om - np.array([ref.dcm for ref in refs])
    foot_errs = np.where(contact, np.hypot(*np.moveaxis(soles - feet, -1, 0)), np.nan)
    terms = reward_terms(
        cfg.reward,
        com_err=np.hypot(*(com - com_ref).T),
        dcm_err=np.hypot(*dcm_err.T),
        zmp_err=np.where(seen, np.hypot(*(zm - zmp_ref).T), np.nan),
        foot_errs=foot_errs,
        vel_err=vel_err,
        tilt=np.hypot(*tilt.T),
        action=np.asarray(actions, dtype=float),
        prev_action=np.asarray(prev_actions, dtype=float),
        torque_ratio=torque_ratio,
    )
    reward = np.zeros(k)
    for name in TERMS:
        reward = reward + terms[name]
    height = np.array([e.data.xpos[e0.robot.pelvis_id, 2] for e in envs])
    tilted = np.abs(tilt).max(axis=1) > cfg.max_tilt
    terminations = [
        "pelvis_height"
        if low
        else "tilt"
        if tip
        else "non_foot_contact"
        if c.non_foot_contact
        else None
        for low, tip, c in zip(height < cfg.min_pelvis_height, tilted, contacts, strict=True)
    ]
    pushes = [e.pushes for e in envs]
    last = [p.history[-1] if p.history else None for p in pushes]
    extra = {
        "command": cmd,
        "com": com3.copy(),
        "com_ref": com_ref,
        "dcm_error": dcm_err,
        "zmp": zm,
        "zmp_ref": zmp_ref,
        "phase": [ref.phase for ref in refs],
        "velocity_avg": v_avg,
        "torque_ratio_max": torque_ratio.max(axis=1),
        "push_active": np.array([p.current is not None for p in pushes]),
        "push_impulse_Ns": np.array([p.delivered if p else 0.0 for p in last]),
        "push_nominal_Ns": np.array([p.impulse if p else 0.0 for p in last]),
        "push_count": np.array([len(p.history) for p in pushes]),
        "time": times,
    }
    return terms, reward, terminations, extra
