"""Measured contact state and centre of mass from simulations' ``MjData``, for N robots at once.

Everything is in the world frame, SI units (N, N·m, m, m/s). Forces are the ones the floor applies
*on* the robot. Only contacts between the floor geom and a robot geom count; robot self-contacts
are ignored.

The batched functions (:func:`measure_contacts_batch`, :func:`com_state_batch`) take N robots,
each with its own ``MjModel`` (the models may differ, e.g. by domain randomization, but share the
robot's sizes and ids) and ``MjData``; their results have a leading axis N. The single-robot
functions (:func:`measure_contacts`, :func:`com_state`) are batches of one.

Timing caveat: after ``mj_step`` the position-dependent fields of ``data`` (``contact``,
``subtree_com``, ``xpos``, ``cvel``) belong to the state at the *start* of that step, while
``qpos``/``qvel`` are already integrated. The functions here read those fields as they are, so they
describe the previous state (a 2 ms lag at 500 Hz) unless ``mj_forward`` ran since.
"""

from __future__ import annotations

import operator
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.control.contact_forces import (
    BatchBuffers,
    ContactTables,
    per_class_sums,
    world_contacts,
)
from lipgym.robots.model import LoadedRobot

__all__ = [
    "UNLOADED_FZ",
    "BatchContactMeasurement",
    "ContactMeasurement",
    "com_state",
    "com_state_batch",
    "measure_contacts",
    "measure_contacts_batch",
]

UNLOADED_FZ = 5.0
"""Normal force (N) below which a foot (or the whole robot) has no meaningful CoP."""

_F64 = NDArray[np.float64]

# the array fields of ContactMeasurement; a batch has them with a leading N, and the scalar fields
# (total_fz, n_contacts, non_foot_contact) as (N,) arrays
_ARRAYS = (
    "force",
    "fz",
    "cop",
    "loaded",
    "sole_centre",
    "wrench_force",
    "wrench_torque",
    "total_force",
    "zmp",
    "n_foot_contacts",
)
_FIELDS = (*_ARRAYS, "total_fz", "n_contacts", "non_foot_contact")
_get_arrays = operator.attrgetter(*_ARRAYS)


def _nan(*shape: int) -> _F64:
    return np.full(shape, np.nan)


@dataclass(eq=False)
class ContactMeasurement:
    """Floor contact forces on one robot; preallocated, refilled in place by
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

    The arrays are views of a batch of one (:class:`BatchContactMeasurement`, which also caches
    the per-robot lookup tables): reuse one measurement per simulation. An array that is
    reassigned (or a copied measurement) gets new views, with its values, on the next call.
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
    _batch: BatchContactMeasurement | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        self._bind()

    def _bind(self) -> BatchContactMeasurement:
        """Make the arrays views of a new batch of one (keeping their values)."""
        batch = BatchContactMeasurement(1, self.threshold)
        views = []
        for name in _ARRAYS:
            view = getattr(batch, name)[0]
            view[...] = getattr(self, name)
            setattr(self, name, view)
            views.append(view)
        batch._bound = tuple(views)
        self._batch = batch
        return batch


class BatchContactMeasurement:
    """Floor contact forces on N robots; preallocated, refilled in place by
    :func:`measure_contacts_batch`. The fields are those of :class:`ContactMeasurement` with a
    leading robot axis N (per-foot axes are (left, right)); they are read-only attributes (write
    into the arrays, do not reassign them), some of them views of shared buffers.

    Attributes:
        n: the number of robots N.
        force, wrench_force: (N, 2, 3) total contact force on each foot (N, world).
        fz: (N, 2) normal force on each foot (N).
        cop: (N, 2, 3) centre of pressure of each foot (m, world, z = floor height); NaN where
            that foot carries less than ``threshold``.
        loaded: (N, 2) whether each foot carries at least ``threshold``.
        sole_centre: (N, 2, 3) world position of each sole centre (m).
        wrench_torque: (N, 2, 3) contact torque about the sole centre (N·m, world).
        total_force: (N, 3) sum of all robot–floor contact forces (N, world).
        total_fz: (N,) normal force summed over all robot–floor contacts (N).
        zmp: (N, 2) measured ZMP (m, world); NaN where ``total_fz < threshold``.
        n_contacts: (N,) number of robot–floor contacts.
        n_foot_contacts: (N, 2) number of floor contacts of each foot.
        non_foot_contact: (N,) whether any robot geom other than the sole geoms touches the floor.
        threshold: the unloaded threshold (N), one for all robots.

    It caches the robot's lookup tables and scratch buffers on first use; reuse one per batch.
    """

    def __init__(self, n: int, threshold: float = UNLOADED_FZ) -> None:
        if isinstance(n, bool) or int(n) != n or n < 1:
            raise ValueError(f"a batch needs n >= 1 robots, got {n!r}")
        n = int(n)
        self.n = n
        self.threshold = float(threshold)
        self._tables: ContactTables | None = None
        self._bound: tuple = ()  # the views a ContactMeasurement holds (batch of one)
        w = self._w = BatchBuffers(n)
        self._force = w.sums[:, :2, :3]
        self._fz = w.sums[:, :2, 2]
        self._total_force = w.sums[:, 3, :3]
        self._total_fz = w.sums[:, 3, 2]
        self._n_foot_contacts = w.counts[:, :2]
        self._n_contacts = w.counts[:, 3]
        self._cop = w.ratio[:, :2]
        self._zmp = w.ratio[:, 3, :2]
        self._loaded = w.above[:, :2]
        self._sole_centre = w.centres[..., :3]
        self._wrench_force = np.zeros((n, 2, 3))
        self._wrench_torque = np.zeros((n, 2, 3))
        self._non_foot_contact = np.zeros(n, dtype=bool)

    force = property(operator.attrgetter("_force"))
    fz = property(operator.attrgetter("_fz"))
    cop = property(operator.attrgetter("_cop"))
    loaded = property(operator.attrgetter("_loaded"))
    sole_centre = property(operator.attrgetter("_sole_centre"))
    wrench_force = property(operator.attrgetter("_wrench_force"))
    wrench_torque = property(operator.attrgetter("_wrench_torque"))
    total_force = property(operator.attrgetter("_total_force"))
    total_fz = property(operator.attrgetter("_total_fz"))
    zmp = property(operator.attrgetter("_zmp"))
    n_contacts = property(operator.attrgetter("_n_contacts"))
    n_foot_contacts = property(operator.attrgetter("_n_foot_contacts"))
    non_foot_contact = property(operator.attrgetter("_non_foot_contact"))

    def __reduce__(self):
        # copies and pickles rebuild the views over their own buffers
        state = {name: getattr(self, name) for name in _FIELDS}
        return _restore, (self.n, self.threshold, state)

    def __repr__(self) -> str:
        return f"BatchContactMeasurement(n={self.n}, n_contacts={self._n_contacts.tolist()})"


def _restore(n: int, threshold: float, state: dict) -> BatchContactMeasurement:
    batch = BatchContactMeasurement(n, threshold)
    for name, value in state.items():
        getattr(batch, name)[...] = value
    return batch


def measure_contacts_batch(
    models: Sequence[mujoco.MjModel],
    datas: Sequence[mujoco.MjData],
    robot: LoadedRobot,
    out: BatchContactMeasurement | None = None,
) -> BatchContactMeasurement:
    """Measure the floor contact forces on N robots from their ``data.contact`` and solver forces.

    For each contact of the floor with a robot geom, ``mj_contactForce`` gives the force in the
    contact frame (normal first); ``frame.reshape(3, 3).T @ f[:3]`` rotates it to the world.
    MuJoCo's contact normal points from geom1 to geom2 and the returned force acts on geom2 (the
    floor plane is geom1 in practice); the sign is flipped when the robot geom is geom1. Per foot:
    total force, normal force, CoP (fz-weighted mean of the contact points, z on the floor), wrench
    about the sole centre. Overall: Σ f, Σ f_z, ZMP, non-foot contacts. The floor is assumed
    horizontal (a plane at its ``geom_pos`` height in ``robot.model``).

    Only the gathering of each robot's arrays and the ``mj_contactForce`` calls (one per contact)
    run per robot; the rest is array math over all robots' contacts. A robot's result depends on
    its own simulation only: bit for bit the same in any batch, and as :func:`measure_contacts`.

    Args:
        models, datas: the N simulations (``data.contact`` and ``efc_force`` current, e.g. after
            ``mj_step`` or ``mj_forward``); the models share the robot's sizes and ids (the
            contact classes come from ``robot``).
        robot: the loaded robot (foot contact geoms, sole frames, floor geom).
        out: a batch measurement of ``n = N`` to refill in place; pass one (reused every call) in
            hot loops, it also caches the lookup tables. A new one when ``None``.

    Returns:
        ``out`` (or the new measurement).
    """
    n = len(datas)
    if len(models) != n:
        raise ValueError(f"got {len(models)} models for {n} datas")
    b = BatchContactMeasurement(n) if out is None else out
    if b.n != n:
        raise ValueError(f"out holds {b.n} robots, got {n} datas")
    s = b._tables
    if s is None or s.robot is not robot:
        s = b._tables = ContactTables(robot)

    w = b._w
    # the sole centres c = p + R l (N, 2, 3), doubled to (c, c) for the cross products
    if w.tables is not s:
        w.index_feet(s)
    xmat = np.concatenate([d.xmat for d in datas])
    if xmat.shape[0] != w.bodies:
        raise ValueError(
            f"the datas have {xmat.shape[0]} bodies, not {n} × {s.robot.model.nbody} (the robot's)"
        )
    xmat = xmat.take(w.xmat_index)
    xpos = np.concatenate([d.xpos for d in datas]).take(w.xpos_index)
    np.multiply(xmat, s.sole_local, out=w.products)
    np.add(xpos, w.prod_x, out=w.centres)
    w.centres += w.prod_y
    w.centres += w.prod_z

    contacts = world_contacts(models, datas, s)
    per_class_sums(contacts, w.class_force, w.class_moment, w.class_counts)
    left, right, other, every = w.rows
    np.add(left, right, out=every)
    every += other
    per = contacts.per_robot
    w.all_count[:] = per
    np.greater(w.other_count, 0, out=b._non_foot_contact)
    # ZMP and CoPs: Σ f_z p_xy / Σ f_z where Σ f_z ≥ threshold, z on the floor
    np.greater_equal(w.fz, b.threshold, out=w.above)
    w.ratio.fill(np.nan)
    np.divide(w.numer, w.fz_col, out=w.ratio_xy, where=w.above_col)
    np.copyto(w.ratio_z, s.floor_z, where=w.above)
    b._wrench_force[:] = b._force
    # τ about the sole centre c = Σ p × f − c × F, the cross products from doubled vectors
    w.feet.take(s.torque_cols, axis=2, out=w.terms)
    tau = b._wrench_torque
    np.subtract(w.t_a, w.t_b, out=tau)
    np.multiply(w.c_shift1, w.f_shift2, out=w.cross)
    np.multiply(w.c_shift2, w.f_shift1, out=w.cross_b)
    w.cross -= w.cross_b
    tau -= w.cross
    if 0 in per:  # no floor contact: exactly zero (also for a non-finite sole centre)
        tau[[k == 0 for k in per]] = 0.0
    return b


def measure_contacts(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    robot: LoadedRobot,
    out: ContactMeasurement | None = None,
) -> ContactMeasurement:
    """Measure the floor contact forces on one robot: :func:`measure_contacts_batch` on a batch
    of one (see there for the method).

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
    b = m._batch
    if (
        b is None
        or len(b._bound) != len(_ARRAYS)
        or not all(map(operator.is_, _get_arrays(m), b._bound))
    ):
        b = m._bind()
    b.threshold = m.threshold
    measure_contacts_batch((model,), (data,), robot, b)
    m.total_fz = b._total_fz.item(0)
    m.n_contacts = b._n_contacts.item(0)
    m.non_foot_contact = b._non_foot_contact.item(0)
    return m


def com_state_batch(
    models: Sequence[mujoco.MjModel], datas: Sequence[mujoco.MjData], robot: LoadedRobot
) -> tuple[_F64, _F64]:
    """Whole-robot centre of mass and its velocity of N robots (m, m/s, world).

    The CoM is ``data.subtree_com[robot.pelvis_id]``: the pelvis carries the free joint, so its
    subtree is the whole robot. (``subtree_com[0]``, the world body's subtree, holds the same point
    only while the robot is the model's sole massive body.) The velocity is
    ``data.subtree_linvel[pelvis]``, which MuJoCo fills only in ``mj_subtreeVel`` — called here
    for each robot; it needs ``cvel`` current (``mj_forward``/``mj_step`` compute it). See the
    module note on the one-step lag after ``mj_step``.

    Returns:
        (com (N, 3), com_vel (N, 3)), new arrays.
    """
    if len(models) != len(datas):
        raise ValueError(f"got {len(models)} models for {len(datas)} datas")
    for model, data in zip(models, datas, strict=True):
        mujoco.mj_subtreeVel(model, data)
    pid = robot.pelvis_id
    return np.array([d.subtree_com[pid] for d in datas]), np.array(
        [d.subtree_linvel[pid] for d in datas]
    )


def com_state(model: mujoco.MjModel, data: mujoco.MjData, robot: LoadedRobot) -> tuple[_F64, _F64]:
    """Whole-robot centre of mass and its velocity (m, m/s, world): :func:`com_state_batch` on a
    batch of one.

    Returns:
        (com (3,), com_vel (3,)), new arrays.
    """
    com, vel = com_state_batch((model,), (data,), robot)
    return com[0], vel[0]
