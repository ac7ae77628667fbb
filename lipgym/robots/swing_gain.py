"""The swinging leg's ZMP gain of a model: how far the multibody ZMP moves per unit of swing-foot
horizontal acceleration (s²), the ``k`` of :mod:`lipgym.gait.swing_zmp`.

With link ``i`` of the swinging leg (mass ``m_i``, CoM height ``z_i``) accelerating horizontally
as the leg swings about its hip (height ``z_h``), ``ẍ_i ≈ ẍ_f (z_h − z_i)/(z_h − z_f)``, and the
ZMP of the whole robot (mass ``M``, CoM height ``h``) moves by ``k ẍ_f`` with

    k = Σ_i m_i (h − z_i)(z_h − z_i) / ((z_h − z_f) M g).
"""

from __future__ import annotations

import mujoco
import numpy as np

from lipgym.robots.model import LegIds, LoadedRobot

__all__ = ["leg_body_ids", "swing_zmp_gain"]


def leg_body_ids(robot: LoadedRobot, leg: LegIds) -> list[int]:
    """Ids of the bodies that swing with ``leg``: the subtree of the body its first joint (the
    hip) moves, foot included."""
    m = robot.model
    hip_body = int(m.jnt_bodyid[leg.joint_ids[0]])
    ids = []
    for b in range(m.nbody):
        a = b
        while a > 0 and a != hip_body:
            a = int(m.body_parentid[a])
        if a == hip_body:
            ids.append(b)
    return ids


def swing_zmp_gain(robot: LoadedRobot, qpos: np.ndarray | None = None) -> float:
    """The gain ``k`` (s²) at pose ``qpos`` (default the nominal crouch), the mean over both legs.

    Heights come from ``mj_kinematics``/``mj_comPos`` at that pose: ``h`` the whole-robot CoM,
    ``z_h`` the hip joint's anchor, ``z_f`` the foot body's CoM, ``z_i`` each leg body's CoM.
    """
    m = robot.model
    d = mujoco.MjData(m)
    d.qpos[:] = robot.crouch_qpos if qpos is None else qpos
    mujoco.mj_kinematics(m, d)
    mujoco.mj_comPos(m, d)
    h = float(d.subtree_com[robot.pelvis_id, 2])
    g = float(np.linalg.norm(m.opt.gravity))
    if g <= 0.0:
        raise ValueError("the model's gravity must be nonzero")
    gains = []
    for leg in robot.legs:
        z_h = float(d.xanchor[leg.joint_ids[0], 2])
        z_f = float(d.xipos[leg.foot_body_id, 2])
        ids = leg_body_ids(robot, leg)
        mass = m.body_mass[ids]
        z = d.xipos[ids, 2]
        gains.append(float(np.sum(mass * (h - z) * (z_h - z))) / ((z_h - z_f) * robot.mass * g))
    return float(np.mean(gains))
