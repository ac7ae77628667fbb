"""Measured contact state and centre of mass from a simulation's ``MjData``.

Everything is in the world frame, SI units (N, N·m, m, m/s). Forces are the ones the floor applies
*on* the robot. Only contacts between the floor geom and a robot geom count; robot self-contacts
are ignored.

Timing caveat: after ``mj_step`` the position-dependent fields of ``data`` (``contact``,
``subtree_com``, ``xpos``, ``cvel``) belong to the state at the *start* of that step, while
``qpos``/``qvel`` are already integrated. The functions here read those fields as they are, so they
describe the previous state (a 2 ms lag at 500 Hz) unless ``mj_forward`` ran since.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.robots.model import LoadedRobot

__all__ = ["UNLOADED_FZ", "ContactMeasurement", "com_state", "measure_contacts"]

UNLOADED_FZ = 5.0
"""Normal force (N) below which a foot (or the whole robot) has no meaningful CoP."""

_F64 = NDArray[np.float64]


def _nan(*shape: int) -> _F64:
    return np.full(shape, np.nan)


@dataclass(eq=False)
class ContactMeasurement:
    """Floor contact forces on the robot; preallocated, refilled in place by
    :func:`measure_contacts`. Per-foot arrays have a leading axis (left, right).

    Attributes:
        force: (2, 3) total contact force on each foot (N, world).
        fz: (2,) normal (world z) force on each foot (N).
        cop: (2, 3) centre of pressure of each foot on the floor (m, world, z = floor height);
            NaN when that foot carries less than ``threshold``.
        loaded: (2,) whether each foot carries at least ``threshold`` normal force.
        sole_centre: (2, 3) world position of each sole centre (m).
        wrench_force: (2, 3) the foot's contact force (N, world) — the same as ``force``, the force
            part of the wrench about the sole centre.
        wrench_torque: (2, 3) contact torque about the sole centre (N·m, world):
            Σ (p − sole_centre) × f over that foot's contacts.
        total_force: (3,) sum of all robot–floor contact forces (N, world).
        total_fz: normal force summed over all robot–floor contacts (N).
        zmp: (2,) measured ZMP / CoP, Σ f_z·p_xy / Σ f_z over all robot–floor contacts (m, world);
            NaN when ``total_fz < threshold``.
        n_contacts: number of robot–floor contacts.
        n_foot_contacts: (2,) number of floor contacts of each foot.
        non_foot_contact: whether any robot geom other than the sole geoms touches the floor.
        threshold: the unloaded threshold used (N).

    A measurement caches per-robot lookup tables on first use; reuse one per simulation.
    """

    force: _F64 = field(default_factory=lambda: np.zeros((2, 3)))
    fz: _F64 = field(default_factory=lambda: np.zeros(2))
    cop: _F64 = field(default_factory=lambda: _nan(2, 3))
    loaded: NDArray[np.bool_] = field(default_factory=lambda: np.zeros(2, dtype=bool))
    sole_centre: _F64 = field(default_factory=lambda: np.zeros((2, 3)))
    wrench_force: _F64 = field(default_factory=lambda: np.zeros((2, 3)))
    wrench_torque: _F64 = field(default_factory=lambda: np.zeros((2, 3)))
    total_force: _F64 = field(default_factory=lambda: np.zeros(3))
    total_fz: float = 0.0
    zmp: _F64 = field(default_factory=lambda: _nan(2))
    n_contacts: int = 0
    n_foot_contacts: NDArray[np.int64] = field(default_factory=lambda: np.zeros(2, dtype=np.int64))
    non_foot_contact: bool = False
    threshold: float = UNLOADED_FZ
    _scratch: _Scratch | None = field(default=None, repr=False)


class _Scratch:
    """Per-robot lookup tables and buffers for :func:`measure_contacts`."""

    def __init__(self, robot: LoadedRobot, capacity: int = 64) -> None:
        model = robot.model
        self.robot = robot
        # per geom: 0 left sole, 1 right sole, 2 other robot geom, 3 the floor, 4 other world geom
        code = np.full(model.ngeom, 2, dtype=np.int64)
        code[model.geom_bodyid == 0] = 4
        code[robot.floor_geom_id] = 3
        for side, leg in enumerate(robot.legs):
            code[leg.contact_geom_ids] = side
        # per geom pair (geom1, geom2): robot class c when the floor is geom1, c + 3 when the floor
        # is geom2, −1 for any pair that is not floor–robot
        c1, c2 = code[:, None], code[None, :]
        self.pair = np.where(
            (c1 == 3) & (c2 <= 2), c2, np.where((c2 == 3) & (c1 <= 2), c1 + 3, -1)
        ).astype(np.int64)
        self.floor_z = float(model.geom_pos[robot.floor_geom_id, 2])
        self.foot_ids = [leg.foot_body_id for leg in robot.legs]
        self.sole_local = [tuple(leg.sole.centre.tolist()) for leg in robot.legs]
        self.classes = np.arange(3)[:, None]
        self.forces = np.zeros((3, 3))
        self.moments = np.zeros((3, 9))
        self._grow(capacity)

    def _grow(self, capacity: int) -> None:
        self.capacity = capacity
        self.f6 = np.zeros((capacity, 6))
        self.fw = np.zeros((capacity, 3))
        self.outer = np.zeros((capacity, 3, 3))
        self.onehot = np.zeros((3, capacity))

    def ensure(self, n: int) -> None:
        if n > self.capacity:
            self._grow(max(n, 2 * self.capacity))


def _zero(m: ContactMeasurement) -> None:
    m.force[:] = 0.0
    m.wrench_force[:] = 0.0
    m.wrench_torque[:] = 0.0
    m.total_force[:] = 0.0
    m.fz[:] = 0.0
    m.n_foot_contacts[:] = 0
    m.total_fz = 0.0
    m.n_contacts = 0
    m.non_foot_contact = False


def measure_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: LoadedRobot,
    out: ContactMeasurement | None = None,
) -> ContactMeasurement:
    """Measure the floor contact forces on the robot from ``data.contact`` and the solver forces.

    For each contact of the floor with a robot geom, ``mj_contactForce`` gives the force in the
    contact frame (normal first); ``frame.reshape(3, 3).T @ f[:3]`` rotates it to the world.
    MuJoCo's contact normal points from geom1 to geom2 and the returned force acts on geom2 (the
    floor plane is geom1 in practice); the sign is flipped when the robot geom is geom1. Per foot:
    total force, normal force, CoP (fz-weighted mean of the contact points, z on the floor), wrench
    about the sole centre. Overall: Σ f, Σ f_z, ZMP, non-foot contacts. The floor is assumed
    horizontal (a plane at its ``geom_pos`` height).

    Args:
        model, data: the simulation (``data.contact`` and ``efc_force`` current, e.g. after
            ``mj_step`` or ``mj_forward``).
        robot: the loaded robot (foot contact geoms, sole frames, floor geom).
        out: a measurement to refill in place; pass one (reused every call) in hot loops, it also
            caches the per-robot lookup tables. A new one when ``None``.

    Returns:
        ``out`` (or the new measurement).
    """
    m = ContactMeasurement() if out is None else out
    s = m._scratch
    if s is None or s.robot is not robot:
        s = m._scratch = _Scratch(robot)

    centre = []
    xmat, xpos = data.xmat, data.xpos
    for body, (lx, ly, lz) in zip(s.foot_ids, s.sole_local, strict=True):
        r, p = xmat[body].tolist(), xpos[body].tolist()
        centre.append(
            (
                p[0] + r[0] * lx + r[1] * ly + r[2] * lz,
                p[1] + r[3] * lx + r[4] * ly + r[5] * lz,
                p[2] + r[6] * lx + r[7] * ly + r[8] * lz,
            )
        )
    m.sole_centre[:] = centre
    m.cop[:] = np.nan
    m.zmp[:] = np.nan
    m.loaded[:] = False

    ncon = data.ncon
    con = data.contact
    geom = con.geom[:ncon]
    code_arr = s.pair[geom[:, 0], geom[:, 1]]
    codes = code_arr.tolist()
    if ncon and min(codes) >= 0:  # every contact is floor–robot (the usual case): slices
        n = ncon
        frame, pos = con.frame[:n], con.pos[:n]
        idx: list[int] = list(range(n))
    else:
        idx = [i for i, c in enumerate(codes) if c >= 0]
        codes = [codes[i] for i in idx]
        code_arr = np.array(codes)
        n = len(idx)
        frame, pos = con.frame[idx], con.pos[idx]
    if n == 0:
        _zero(m)
        return m
    s.ensure(n)

    f6 = s.f6
    for k, i in enumerate(idx):
        mujoco.mj_contactForce(model, data, i, f6[k])
    fw = s.fw[:n]
    np.matmul(f6[:n, None, :3], frame.reshape(n, 3, 3), out=fw[:, None, :])  # frame.T @ f
    if max(codes) >= 3:  # robot geom is geom1: the returned force acted on the floor
        for k, c in enumerate(codes):
            if c >= 3:
                fw[k] *= -1.0
        codes = [c % 3 for c in codes]
        code_arr = np.array(codes)

    onehot = s.onehot[:, :n]
    np.equal(code_arr, s.classes, out=onehot)  # rows: left sole, right sole, other robot geoms
    np.matmul(onehot, fw, out=s.forces)
    # per class c: G[c, 3j + k] = Σ p_j f_k, holding the moments about the origin and Σ f_z p
    np.multiply(pos[:, :, None], fw[:, None, :], out=s.outer[:n])
    np.matmul(onehot, s.outer[:n].reshape(n, 9), out=s.moments)
    forces = s.forces.tolist()
    g = s.moments.tolist()

    total = [forces[0][j] + forces[1][j] + forces[2][j] for j in range(3)]
    total_fz = total[2]
    m.total_force[:] = total
    m.total_fz = total_fz
    m.n_contacts = n
    m.n_foot_contacts[:] = (codes.count(0), codes.count(1))
    m.non_foot_contact = 2 in codes
    if total_fz >= m.threshold:
        m.zmp[:] = (
            (g[0][2] + g[1][2] + g[2][2]) / total_fz,
            (g[0][5] + g[1][5] + g[2][5]) / total_fz,
        )
    m.force[:] = forces[:2]
    m.wrench_force[:] = forces[:2]
    for side in (0, 1):
        fx, fy, fz = forces[side]
        gs = g[side]
        cx, cy, cz = centre[side]
        # τ about the sole centre c = Σ p × f − c × F
        m.wrench_torque[side] = (
            gs[5] - gs[7] - (cy * fz - cz * fy),
            gs[6] - gs[2] - (cz * fx - cx * fz),
            gs[1] - gs[3] - (cx * fy - cy * fx),
        )
        m.fz[side] = fz
        if fz >= m.threshold:
            m.loaded[side] = True
            m.cop[side] = (gs[2] / fz, gs[5] / fz, s.floor_z)
    return m


def com_state(model: mujoco.MjModel, data: mujoco.MjData, robot: LoadedRobot) -> tuple[_F64, _F64]:
    """Whole-robot centre of mass and its velocity (m, m/s, world).

    The CoM is ``data.subtree_com[robot.pelvis_id]``: the pelvis carries the free joint, so its
    subtree is the whole robot. (``subtree_com[0]``, the world body's subtree, holds the same point
    only while the robot is the model's sole massive body.) The velocity is
    ``data.subtree_linvel[pelvis]``, which MuJoCo fills only in ``mj_subtreeVel`` — called here; it
    needs ``cvel`` current (``mj_forward``/``mj_step`` compute it). See the module note on the
    one-step lag after ``mj_step``.

    Returns:
        (com (3,), com_vel (3,)), copies.
    """
    mujoco.mj_subtreeVel(model, data)
    pid = robot.pelvis_id
    return data.subtree_com[pid].copy(), data.subtree_linvel[pid].copy()
