"""Load a :class:`RobotSpec` into MuJoCo: the model with a floor, resolved ids, gains, crouch reset.

Gains (checked on MuJoCo 4.0.1). A MJCF ``position`` actuator compiles to ``gaintype`` fixed,
``biastype`` affine, force = ``gainprm[0]·ctrl + biasprm[0] + biasprm[1]·q + biasprm[2]·q̇`` with
``gainprm[0] = kp``, ``biasprm[1] = −kp``, ``biasprm[2] = −kv``. ``dampratio`` is a compile-time
attribute: the :class:`mujoco.MjSpec` holds it as a *positive* ``biasprm[2]`` and the compiler
turns it into ``−kv`` from the joint's reflected inertia at ``qpos0`` (G1 legs: kv 4.5–15.8
N·m·s/rad). The compiled value is then a plain ``−kv``: changing ``gainprm``/``biasprm[1]``
afterwards (or calling ``mj_setConst``) does not recompute it. So :func:`apply_gains` sets, on
each leg actuator, ``gainprm[0] = kp``, ``biasprm[1] = −kp`` and ``biasprm[2] = −kd`` with the
spec's gains: the leg joint torque is the drive's PD ``kp·(ctrl − q) − kd·q̇``, clamped as a whole
to the joint's ``actuatorfrcrange`` (as a real drive's torque limit), besides the joints'
frictionloss 0.3 N·m; ``implicitfast`` integrates the ``kd`` term implicitly. A velocity
feed-forward ``ctrl = q_des + kd·q̇_des/kp`` then makes it ``kp·(q_des − q) + kd·(q̇_des − q̇)``:
damping of the velocity *error*, so a fast swing costs no torque (a passive ``dof_damping`` of the
same size would have to be overcome by the actuator and saturated the swing hip at 0.25 m/s).
Arm and waist actuators keep the model's gains (kp 500, kv from dampratio 1).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
from numpy.typing import NDArray
from scipy.optimize import least_squares

from lipgym.robots.assets import resolve_mjcf
from lipgym.robots.g1 import G1
from lipgym.robots.spec import LEGS, RobotSpec, SoleFrame, sole_frame_from_spheres

__all__ = [
    "LegIds",
    "LoadedRobot",
    "apply_gains",
    "foot_tilt",
    "load_model",
    "reset_to_crouch",
    "solve_crouch",
]

_IntArray = NDArray[np.int64]


@dataclass(frozen=True, eq=False)
class LegIds:
    """Resolved MuJoCo ids of one leg; joint-indexed arrays follow ``RobotSpec.leg_joints``.

    Attributes:
        name: ``"left"`` or ``"right"``.
        joint_ids: (n,) joint ids.
        qpos_adr: (n,) addresses of the joints in ``qpos``.
        dof_adr: (n,) addresses of the joints in ``qvel`` / ``dof_*``.
        actuator_ids: (n,) ids of the actuators driving those joints.
        foot_body_id: id of the foot body.
        foot_site_id: id of the ankle site, −1 when the spec names none.
        contact_geom_ids: ids of the foot's colliding geoms (the sole spheres).
        sole: the sole in the foot body frame, derived from those geoms.
        torque_limits: (n,) symmetric joint torque limits read from ``jnt_actfrcrange`` (N·m).
    """

    name: str
    joint_ids: _IntArray
    qpos_adr: _IntArray
    dof_adr: _IntArray
    actuator_ids: _IntArray
    foot_body_id: int
    foot_site_id: int
    contact_geom_ids: _IntArray
    sole: SoleFrame
    torque_limits: NDArray[np.float64]


@dataclass(frozen=True, eq=False)
class LoadedRobot:
    """A compiled model plus the ids the walking stack uses.

    Attributes:
        model: the compiled model, floor included, leg gains from the spec applied.
        spec: the spec it was loaded from.
        mjcf_path: the MJCF file that was read.
        pelvis_id: floating-base body id (``data.subtree_com[pelvis_id]`` is the whole-robot CoM).
        floor_geom_id: id of the floor plane geom.
        legs: (left, right) leg ids.
        actuator_qpos_adr: (nu,) ``qpos`` address of each actuator's joint.
        actuator_dof_adr: (nu,) ``qvel`` address of each actuator's joint.
        crouch_qpos: (nq,) nominal crouch: spec angles, pelvis upright at x = y = 0 and at the
            height that puts the lowest sole point on the floor.
        crouch_ctrl: (nu,) position targets holding the crouch (the crouch joint angles).
    """

    model: mujoco.MjModel
    spec: RobotSpec
    mjcf_path: Path
    pelvis_id: int
    floor_geom_id: int
    legs: tuple[LegIds, LegIds]
    actuator_qpos_adr: _IntArray
    actuator_dof_adr: _IntArray
    crouch_qpos: NDArray[np.float64]
    crouch_ctrl: NDArray[np.float64]

    @property
    def left(self) -> LegIds:
        """The left leg."""
        return self.legs[0]

    @property
    def right(self) -> LegIds:
        """The right leg."""
        return self.legs[1]

    @property
    def leg_qpos_adr(self) -> _IntArray:
        """(2n,) left then right leg ``qpos`` addresses."""
        return np.concatenate([leg.qpos_adr for leg in self.legs])

    @property
    def leg_dof_adr(self) -> _IntArray:
        """(2n,) left then right leg ``qvel`` addresses."""
        return np.concatenate([leg.dof_adr for leg in self.legs])

    @property
    def leg_actuator_ids(self) -> _IntArray:
        """(2n,) left then right leg actuator ids."""
        return np.concatenate([leg.actuator_ids for leg in self.legs])

    @property
    def crouch_pelvis_height(self) -> float:
        """Pelvis height of the nominal crouch (m)."""
        return float(self.crouch_qpos[2])

    @property
    def mass(self) -> float:
        """Total robot mass (kg)."""
        return float(self.model.body_subtreemass[self.pelvis_id])


def _id(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int:
    idx = mujoco.mj_name2id(model, kind, name)
    if idx < 0:
        raise KeyError(f"{kind.name.removeprefix('mjOBJ_').lower()} {name!r} not in the model")
    return int(idx)


def _compile_with_floor(path: Path, floor_name: str) -> mujoco.MjModel:
    """Compile ``path``; add a plane named ``floor_name`` to the world if there is none."""
    mjspec = mujoco.MjSpec.from_file(str(path))
    if mjspec.geom(floor_name) is None:
        mjspec.worldbody.add_geom(
            name=floor_name, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05]
        )
    return mjspec.compile()


def _actuator_for_joint(model: mujoco.MjModel, joint_id: int) -> int:
    hits = [
        i
        for i in range(model.nu)
        if model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        and model.actuator_trnid[i, 0] == joint_id
    ]
    if len(hits) != 1:
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, joint_id)
        raise ValueError(f"joint {name!r} needs exactly one joint actuator, found {len(hits)}")
    return hits[0]


def _resolve_leg(model: mujoco.MjModel, spec: RobotSpec, side: int) -> LegIds:
    joints = np.array(
        [_id(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in spec.leg_joints[side]], dtype=np.int64
    )
    if np.any(model.jnt_type[joints] != mujoco.mjtJoint.mjJNT_HINGE):
        raise ValueError(f"{LEGS[side]} leg joints must all be hinges")
    foot = _id(model, mujoco.mjtObj.mjOBJ_BODY, spec.foot_bodies[side])
    site_name = spec.foot_sites[side]
    site = _id(model, mujoco.mjtObj.mjOBJ_SITE, site_name) if site_name else -1

    geoms = np.array(
        [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == foot and (model.geom_contype[g] or model.geom_conaffinity[g])
        ],
        dtype=np.int64,
    )
    if geoms.size == 0:
        raise ValueError(f"foot body {spec.foot_bodies[side]!r} has no colliding geoms")
    if np.any(model.geom_type[geoms] != mujoco.mjtGeom.mjGEOM_SPHERE):
        raise ValueError(f"foot {spec.foot_bodies[side]!r}: only sphere contact geoms supported")
    sole = sole_frame_from_spheres(model.geom_pos[geoms], model.geom_size[geoms, 0])
    if np.any(np.abs(sole.size - np.asarray(spec.sole_size)) > 5e-3):
        raise ValueError(
            f"{LEGS[side]} sole from the contact geoms is {sole.size.round(4).tolist()} m, "
            f"the spec says {list(spec.sole_size)} m"
        )

    if np.any(~model.jnt_actfrclimited[joints].astype(bool)):
        raise ValueError(f"{LEGS[side]} leg joints must have actuatorfrcrange torque limits")
    rng = model.jnt_actfrcrange[joints]
    limits = rng[:, 1].copy()
    if np.any(np.abs(rng[:, 0] + rng[:, 1]) > 1e-9) or np.any(
        np.abs(limits - np.asarray(spec.leg_torque_limits)) > 1e-6
    ):
        raise ValueError(
            f"{LEGS[side]} leg torque limits in the model {rng.tolist()} differ from the spec "
            f"{list(spec.leg_torque_limits)}"
        )

    return LegIds(
        name=LEGS[side],
        joint_ids=joints,
        qpos_adr=model.jnt_qposadr[joints].astype(np.int64),
        dof_adr=model.jnt_dofadr[joints].astype(np.int64),
        actuator_ids=np.array([_actuator_for_joint(model, j) for j in joints], dtype=np.int64),
        foot_body_id=foot,
        foot_site_id=site,
        contact_geom_ids=geoms,
        sole=sole,
        torque_limits=limits,
    )


def apply_gains(model: mujoco.MjModel, robot: LoadedRobot) -> None:
    """Write the spec's leg gains into ``model`` (see the module docstring for the convention).

    Leg actuators: ``gainprm[0] = kp``, ``biasprm[1] = −kp``, ``biasprm[2] = −kd``. Other
    actuators and all joints' passive parameters are left as they are.
    """
    spec = robot.spec
    kp = np.asarray(spec.leg_kp * 2)
    kd = np.asarray(spec.leg_kd * 2)
    act = robot.leg_actuator_ids
    if np.any(model.actuator_gaintype[act] != mujoco.mjtGain.mjGAIN_FIXED) or np.any(
        model.actuator_biastype[act] != mujoco.mjtBias.mjBIAS_AFFINE
    ):
        raise ValueError("leg actuators must be position actuators (fixed gain, affine bias)")
    if np.any(np.abs(model.actuator_gear[act, 0] - 1.0) > 1e-12):
        raise ValueError("leg actuators must have gear 1")
    model.actuator_gainprm[act, 0] = kp
    model.actuator_biasprm[act, 0] = 0.0
    model.actuator_biasprm[act, 1] = -kp
    model.actuator_biasprm[act, 2] = -kd


def _sole_points_world(data: mujoco.MjData, robot: LoadedRobot) -> NDArray[np.float64]:
    return np.vstack(
        [
            leg.sole.points_world(data.xpos[leg.foot_body_id], data.xmat[leg.foot_body_id])
            for leg in robot.legs
        ]
    )


def foot_tilt(data: mujoco.MjData, leg: LegIds) -> tuple[float, float]:
    """(roll, pitch) of a foot body in the world (rad), ZYX Euler angles of ``data.xmat``."""
    rot = data.xmat[leg.foot_body_id].reshape(3, 3)
    roll = float(np.arctan2(rot[2, 1], rot[2, 2]))
    pitch = float(np.arcsin(np.clip(-rot[2, 0], -1.0, 1.0)))
    return roll, pitch


def _pose_qpos(
    model: mujoco.MjModel,
    spec: RobotSpec,
    legs: tuple[LegIds, LegIds],
    leg_qpos: NDArray[np.float64],
) -> NDArray[np.float64]:
    """qpos with all hinges at 0 but the spec's other crouch joints and ``leg_qpos`` on both legs;
    the free joint at the origin, upright."""
    qpos = np.zeros(model.nq)
    root = model.body_jntadr[_id(model, mujoco.mjtObj.mjOBJ_BODY, spec.pelvis_body)]
    if root < 0 or model.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE:
        raise ValueError(f"body {spec.pelvis_body!r} must carry the free joint")
    adr = model.jnt_qposadr[root]
    qpos[adr + 3] = 1.0  # identity quaternion (w, x, y, z)
    for name, value in spec.crouch_other_qpos:
        qpos[model.jnt_qposadr[_id(model, mujoco.mjtObj.mjOBJ_JOINT, name)]] = value
    for leg in legs:
        qpos[leg.qpos_adr] = leg_qpos
    return qpos


def _lift_to_floor(
    model: mujoco.MjModel, data: mujoco.MjData, robot: LoadedRobot, root_adr: int
) -> None:
    """Shift the free joint in z so that the lowest sole point is at z = 0 (kinematics updated)."""
    mujoco.mj_kinematics(model, data)
    data.qpos[root_adr + 2] -= _sole_points_world(data, robot).min(axis=0)[2]
    mujoco.mj_kinematics(model, data)


def solve_crouch(robot: LoadedRobot, com_height: float | None = None) -> NDArray[np.float64]:
    """Solve the sagittal crouch: one leg's joint angles (n,) in rad, the same for both legs.

    The joints at ``spec.leg_pitch_indices`` (hip pitch, knee, ankle pitch) are solved, the other
    leg joints keep ``spec.crouch_leg_qpos``; pelvis upright. Conditions: both feet flat (zero
    pitch), whole-body CoM ``com_height`` (default ``spec.com_height``) above the sole plane and,
    in x, over the mean of the two sole centres. Starts from ``spec.crouch_leg_qpos``.
    """
    model, spec = robot.model, robot.spec
    height = spec.com_height if com_height is None else float(com_height)
    data = mujoco.MjData(model)
    idx = list(spec.leg_pitch_indices)
    base = np.asarray(spec.crouch_leg_qpos, dtype=float)

    def residual(x: NDArray[np.float64]) -> NDArray[np.float64]:
        leg_q = base.copy()
        leg_q[idx] = x
        data.qpos[:] = _pose_qpos(model, spec, robot.legs, leg_q)
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        com = data.subtree_com[robot.pelvis_id]
        soles = np.array(
            [
                leg.sole.to_world(data.xpos[leg.foot_body_id], data.xmat[leg.foot_body_id])
                for leg in robot.legs
            ]
        ).mean(axis=0)
        pitch = np.mean([foot_tilt(data, leg)[1] for leg in robot.legs])
        return np.array([com[2] - soles[2] - height, com[0] - soles[0], pitch])

    sol = least_squares(residual, base[idx], xtol=1e-12, ftol=1e-12, gtol=1e-12)
    if not sol.success or np.max(np.abs(sol.fun)) > 1e-6:
        raise RuntimeError(f"crouch solve failed: residual {sol.fun}")
    out = base.copy()
    out[idx] = sol.x
    return out


def load_model(
    spec: RobotSpec = G1, menagerie_path: str | os.PathLike[str] | None = None
) -> LoadedRobot:
    """Load ``spec`` from the Menagerie (see :func:`lipgym.robots.assets.find_menagerie`).

    Compiles the MJCF (adding a floor plane if it has none), resolves and checks the ids (torque
    limits and sole size against the spec), derives each sole from the foot's contact spheres,
    applies the spec's leg gains (:func:`apply_gains`) and computes the nominal crouch.
    """
    path = resolve_mjcf(spec.mjcf, menagerie_path)
    model = _compile_with_floor(path, spec.floor_geom)
    pelvis = _id(model, mujoco.mjtObj.mjOBJ_BODY, spec.pelvis_body)
    floor = _id(model, mujoco.mjtObj.mjOBJ_GEOM, spec.floor_geom)
    legs = (_resolve_leg(model, spec, 0), _resolve_leg(model, spec, 1))

    act_jnt = model.actuator_trnid[:, 0]
    if np.any(model.actuator_trntype != mujoco.mjtTrn.mjTRN_JOINT):
        raise ValueError("all actuators must have joint transmissions")
    act_qpos = model.jnt_qposadr[act_jnt].astype(np.int64)
    act_dof = model.jnt_dofadr[act_jnt].astype(np.int64)

    qpos = _pose_qpos(model, spec, legs, np.asarray(spec.crouch_leg_qpos, dtype=float))
    robot = LoadedRobot(
        model=model,
        spec=spec,
        mjcf_path=path,
        pelvis_id=pelvis,
        floor_geom_id=floor,
        legs=legs,
        actuator_qpos_adr=act_qpos,
        actuator_dof_adr=act_dof,
        crouch_qpos=qpos,
        crouch_ctrl=qpos[act_qpos].copy(),
    )
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    _lift_to_floor(model, data, robot, int(model.jnt_qposadr[model.body_jntadr[pelvis]]))
    robot.crouch_qpos[:] = data.qpos
    apply_gains(model, robot)
    return robot


def reset_to_crouch(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: LoadedRobot,
    rng: np.random.Generator | None = None,
    noise: float = 0.0,
) -> None:
    """Reset ``data`` to the nominal crouch, standing on the floor, and hold it with ``ctrl``.

    ``data`` is reset (``mj_resetData``), ``qpos`` set to ``robot.crouch_qpos``, ``qvel`` to 0 and
    ``ctrl`` to ``robot.crouch_ctrl`` (the nominal targets, without noise). With ``noise > 0``,
    every actuated joint angle (rad) and velocity (rad/s) gets independent N(0, noise²) noise from
    ``rng`` (a fresh ``default_rng()`` when ``None``), angles clipped to the joint ranges; the base
    stays upright with zero velocity. Finally the pelvis height is set so that the lowest sole point
    touches z = 0, and ``mj_forward`` runs.
    """
    if noise < 0:
        raise ValueError("noise must be >= 0")
    mujoco.mj_resetData(model, data)
    data.qpos[:] = robot.crouch_qpos
    data.qvel[:] = 0.0
    if noise > 0:
        rng = np.random.default_rng() if rng is None else rng
        qadr, dadr = robot.actuator_qpos_adr, robot.actuator_dof_adr
        jnt = model.actuator_trnid[:, 0]
        q = data.qpos[qadr] + rng.normal(0.0, noise, size=qadr.size)
        limited = model.jnt_limited[jnt].astype(bool)
        lo, hi = model.jnt_range[jnt, 0], model.jnt_range[jnt, 1]
        data.qpos[qadr] = np.where(limited, np.clip(q, lo, hi), q)
        data.qvel[dadr] = rng.normal(0.0, noise, size=dadr.size)
    data.ctrl[:] = robot.crouch_ctrl
    root = int(model.jnt_qposadr[model.body_jntadr[robot.pelvis_id]])
    _lift_to_floor(model, data, robot, root)
    mujoco.mj_forward(model, data)
