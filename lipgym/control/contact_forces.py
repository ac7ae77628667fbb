"""Robot–floor contact forces of N robots in the world frame, and their per-class sums.

The building blocks of :func:`lipgym.control.sensors.measure_contacts_batch`: the robots'
contacts are concatenated in robot order, each contact's force comes from ``mj_contactForce`` and
is rotated to the world in one stacked product, and the per-robot, per-class sums are one-hot
matrix products of each robot's own contacts, stacked over the robots that have the same number
of contacts. A robot's sums are therefore the same arithmetic, in the same order, whatever the
other robots in the batch are (and as on its own). :class:`BatchBuffers` holds a batch
measurement's buffers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.robots.model import LoadedRobot

__all__ = ["BatchBuffers", "ContactTables", "WorldContacts", "per_class_sums", "world_contacts"]

_F64 = NDArray[np.float64]
_I64 = NDArray[np.int64]

N_CLASSES = 3
"""Contact classes of a robot geom on the floor: 0 left sole, 1 right sole, 2 any other geom."""


class ContactTables:
    """Lookup tables of one robot (from ``robot.model``) and scratch buffers for the contacts.

    Attributes:
        robot: the robot the tables belong to.
        pair: (ngeom, ngeom) class of a contact by (geom1, geom2): c when the floor is geom1,
            c + 3 when the floor is geom2, −1 for a pair that is not floor–robot; ``pair_flat``
            the same raveled, at ``(geom1, geom2) · pair_index``.
        floor_z: the floor's height (m).
        foot_rows: (2, 1) foot body ids (left, right), a column for gathering.
        sole_local: (2, 18) each foot's sole-centre coordinates in its body frame (m), each
            repeated 6 times (lx ×6, ly ×6, lz ×6), matching ``rot_cols``.
    """

    # doubled vectors (v, v), whose slices [1:4], [2:5] are the cyclic shifts of v: the columns of
    # xmat that give (R[:, 0], R[:, 0], R[:, 1], R[:, 1], R[:, 2], R[:, 2]) and of xpos (p, p)
    rot_cols = np.array([0, 3, 6, 0, 3, 6, 1, 4, 7, 1, 4, 7, 2, 5, 8, 2, 5, 8])
    pos_cols = np.array([0, 1, 2, 0, 1, 2])
    # columns of a row (Σ f (3), Σ p_j f_k at 3 + 3j + k (9)) that give the terms of Σ p × f,
    # (Σ p_y f_z, Σ p_z f_x, Σ p_x f_y) and (Σ p_z f_y, Σ p_x f_z, Σ p_y f_x), then Σ f doubled
    torque_cols = np.array([8, 9, 4, 10, 5, 6, 0, 1, 2, 0, 1, 2])
    classes = np.arange(N_CLASSES)[:, None]

    def __init__(self, robot: LoadedRobot, capacity: int = 64) -> None:
        model = robot.model
        self.robot = robot
        # per geom: 0 left sole, 1 right sole, 2 other robot geom, 3 the floor, 4 other world geom
        code = np.full(model.ngeom, 2, dtype=np.int64)
        code[model.geom_bodyid == 0] = 4
        code[robot.floor_geom_id] = 3
        for side, leg in enumerate(robot.legs):
            code[leg.contact_geom_ids] = side
        c1, c2 = code[:, None], code[None, :]
        self.pair = np.where(
            (c1 == 3) & (c2 <= 2), c2, np.where((c2 == 3) & (c1 <= 2), c1 + 3, -1)
        ).astype(np.int64)
        self.pair_flat = self.pair.ravel()
        self.pair_index = np.array([model.ngeom, 1], dtype=np.int32)  # (g1, g2) → flat index
        self.floor_z = float(model.geom_pos[robot.floor_geom_id, 2])
        self.foot_rows = np.array([[leg.foot_body_id] for leg in robot.legs])
        sole = np.array([leg.sole.centre for leg in robot.legs], dtype=float)
        self.sole_local = np.repeat(sole, 6, axis=1)  # (2, 18): lx ×6, ly ×6, lz ×6
        self._grow(capacity)

    def _grow(self, capacity: int) -> None:
        self.capacity = capacity
        self.f6 = np.zeros((capacity, 6))
        self.rows = list(self.f6)  # one (6,) view per contact, for mj_contactForce
        self.fw = np.zeros((capacity, 3))

    def ensure(self, n: int) -> None:
        """Room for ``n`` contacts."""
        if n > self.capacity:
            self._grow(max(n, 2 * self.capacity))


@dataclass(eq=False)
class WorldContacts:
    """The robot–floor contacts of N robots, concatenated in robot order (C of them).

    Attributes:
        cls: (C,) class of each contact (0 left sole, 1 right sole, 2 other geom).
        force: (C, 3) force of the floor on the robot (N, world); a view of the tables' buffer,
            valid until their next use.
        pos: (C, 3) contact point (m, world).
        per_robot: the number of contacts of each robot (N ints).
    """

    cls: _I64
    force: _F64
    pos: _F64
    per_robot: list[int]


def world_contacts(
    models: Sequence[mujoco.MjModel], datas: Sequence[mujoco.MjData], tables: ContactTables
) -> WorldContacts:
    """Gather the floor–robot contacts of the N robots and their world forces.

    ``mj_contactForce`` (one call per contact) gives the force in the contact frame, normal
    first; ``frame.reshape(3, 3).T @ f[:3]`` rotates it to the world. MuJoCo's normal points from
    geom1 to geom2 and the force acts on geom2: the sign is flipped when the robot geom is geom1.
    """
    n = len(datas)
    ncon = [d.ncon for d in datas]
    total = sum(ncon)
    if total == 0:
        return _no_contacts(n)
    tables.ensure(total)
    rows = iter(tables.rows)
    cons = []
    for model, data, k in zip(models, datas, ncon, strict=True):
        if k:
            cons.append(data.contact)
            for i in range(k):
                mujoco.mj_contactForce(model, data, i, next(rows))
    if len(cons) == 1:  # one robot's contact arrays, as they are
        geom, frame, pos = cons[0].geom, cons[0].frame, cons[0].pos
    else:
        geom = np.concatenate([c.geom for c in cons])
        frame = np.concatenate([c.frame for c in cons])
        pos = np.concatenate([c.pos for c in cons])
    f6 = tables.f6[:total]
    codes = tables.pair_flat.take(geom.dot(tables.pair_index))
    listed = codes.tolist()
    per = ncon
    if min(listed) < 0:  # contacts that are not floor–robot: dropped
        sel = np.flatnonzero(codes >= 0)
        if not sel.size:
            return _no_contacts(n)
        codes, frame, pos, f6 = codes[sel], frame[sel], pos[sel], f6[sel]
        per = np.bincount(np.repeat(np.arange(n), ncon)[sel], minlength=n).tolist()
    k = codes.size
    fw = tables.fw[:k]
    np.matmul(f6[:, None, :3], frame.reshape(k, 3, 3), out=fw[:, None, :])  # frame.T @ f
    if max(listed) >= 3:  # robot geom is geom1: the returned force acted on the floor
        flip = codes >= 3
        fw[flip] *= -1.0
        codes = codes % 3
    return WorldContacts(codes, fw, pos, per)


def _no_contacts(n: int) -> WorldContacts:
    return WorldContacts(np.zeros(0, dtype=np.int64), np.zeros((0, 3)), np.zeros((0, 3)), [0] * n)


def per_class_sums(contacts: WorldContacts, force: _F64, moment: _F64, counts: _I64) -> None:
    """Per robot and contact class: the force sum, the moment sums about the world origin and
    the number of contacts, written into ``force``, ``moment`` and ``counts``.

    Each robot's sums are the one-hot products ``onehot (3, c) @ f (c, 3)`` and
    ``onehot @ (p f^T) (c, 9)`` of its own c contacts; robots with the same c share one stacked
    product (a BLAS product's summation order depends on its size, so robots are never padded).

    Args:
        contacts: the N robots' contacts.
        force: (N, 3, 3) filled with ``force[r, class] = Σ f`` (N, world) over robot r's
            contacts of that class.
        moment: (N, 3, 9) filled with ``moment[r, class, 3j + k] = Σ p_j f_k`` (N·m).
        counts: (N, 3) int, filled with the number of contacts per robot and class.
    """
    per = contacts.per_robot
    n = len(per)
    c = contacts.cls.size
    if c == 0:
        force[:] = 0.0
        moment[:] = 0.0
        counts[:] = 0
        return
    fw, cls = contacts.force, contacts.cls
    outer = (contacts.pos[:, :, None] * fw[:, None, :]).reshape(c, 9)
    sizes = set(per)
    if len(sizes) == 1:  # every robot has the same number of contacts: no gather
        size = c // n
        onehot = np.empty((n, N_CLASSES, size))
        np.equal(cls.reshape(n, 1, size), ContactTables.classes, out=onehot)
        np.matmul(onehot, fw.reshape(n, size, 3), out=force)
        np.matmul(onehot, outer.reshape(n, size, 9), out=moment)
        counts[:] = np.add.reduce(onehot, axis=2)
        return
    per_arr = np.array(per)
    starts = np.cumsum(per_arr) - per_arr
    if 0 in sizes:
        sizes.discard(0)
        empty = per_arr == 0
        force[empty] = 0.0
        moment[empty] = 0.0
        counts[empty] = 0
    for size in sizes:
        robots = np.flatnonzero(per_arr == size)
        ix = starts[robots, None] + np.arange(size)
        onehot = np.empty((robots.size, N_CLASSES, size))
        np.equal(cls[ix][:, None, :], ContactTables.classes, out=onehot)
        force[robots] = onehot @ fw[ix]
        moment[robots] = onehot @ outer[ix]
        counts[robots] = np.add.reduce(onehot, axis=2)


class BatchBuffers:
    """The buffers of a batch measurement of N robots, with the views of them that each call
    uses made once (each view costs a NumPy call).

    Per robot, rows (left sole, right sole, other geoms, all contacts): ``sums`` (N, 4, 12) Σ f
    (3) and Σ p_j f_k (9), ``counts`` (N, 4) the number of contacts, ``ratio`` (N, 4, 3)
    Σ f_z p_xy / Σ f_z and the floor z, ``above`` (N, 4) Σ f_z ≥ threshold. ``centres`` (N, 2, 6)
    the sole centres doubled (c, c); ``terms`` (N, 2, 12) the feet's Σ p × f terms and Σ f
    doubled (``ContactTables.torque_cols``).
    """

    def __init__(self, n: int) -> None:
        sums = self.sums = np.zeros((n, 4, 12))
        self.class_force, self.class_moment = sums[:, :3, :3], sums[:, :3, 3:]
        self.rows = sums[:, 0], sums[:, 1], sums[:, 2], sums[:, 3]
        self.feet = sums[:, :2]
        self.fz, self.fz_col, self.numer = sums[..., 2], sums[..., 2:3], sums[..., 5:9:3]
        counts = self.counts = np.zeros((n, 4), dtype=np.int64)
        self.class_counts, self.other_count, self.all_count = (
            counts[:, :3],
            counts[:, 2],
            counts[:, 3],
        )
        ratio = self.ratio = np.full((n, 4, 3), np.nan)
        self.ratio_xy, self.ratio_z = ratio[..., :2], ratio[..., 2]
        above = self.above = np.zeros((n, 4), dtype=bool)
        self.above_col = above[..., None]
        centres = self.centres = np.zeros((n, 2, 6))
        self.products = np.zeros((n, 2, 18))
        self.prod_x, self.prod_y, self.prod_z = (self.products[..., k : k + 6] for k in (0, 6, 12))
        self.c_shift1, self.c_shift2 = centres[..., 1:4], centres[..., 2:5]
        terms = self.terms = np.zeros((n, 2, 12))
        self.t_a, self.t_b = terms[..., 0:3], terms[..., 3:6]
        self.f_shift2, self.f_shift1 = terms[..., 8:11], terms[..., 7:10]
        self.cross, self.cross_b = np.zeros((n, 2, 3)), np.zeros((n, 2, 3))
        self.n = n
        self.tables: ContactTables | None = None

    def index_feet(self, tables: ContactTables) -> None:
        """The flat indices into the N robots' concatenated ``xmat``/``xpos`` of the feet's
        (N, 2, 18) rotation columns and (N, 2, 6) positions (``ContactTables.rot_cols``,
        ``pos_cols``)."""
        body = np.arange(self.n)[:, None, None] * tables.robot.model.nbody + tables.foot_rows
        self.bodies = self.n * tables.robot.model.nbody
        self.xmat_index = body * 9 + tables.rot_cols
        self.xpos_index = body * 3 + tables.pos_cols
        self.tables = tables
