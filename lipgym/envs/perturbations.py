"""Pushes at the pelvis, per-episode domain randomization and rough terrain of the simulated model.

The controller keeps the *nominal* model (its IK, feed-forward and CoM estimate); only the
simulation's copy is randomized (and, with ``terrain="rough"``, has a heightfield floor), so
randomization is a real model mismatch for the prior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from lipgym.envs.config import PerturbationConfig
from lipgym.robots import LoadedRobot, apply_gains

__all__ = [
    "DomainRandomizer",
    "Push",
    "PushSchedule",
    "RoughTerrain",
    "step_with_forces",
    "subtree_masses",
]

_NO_FORCE = np.zeros(2)
_NO_FORCE.flags.writeable = False


def step_with_forces(model: mujoco.MjModel, data: mujoco.MjData, body: int, forces) -> None:
    """``len(forces)`` physics substeps, substep ``k`` with the horizontal force ``forces[k]``
    (world x, y, N; e.g. :meth:`PushSchedule.forces`) on ``body``: each run of equal forces in
    one ``mj_step`` call (which releases the GIL)."""
    xfrc = data.xfrc_applied[body]
    k, n = 0, len(forces)
    while k < n:
        f, j = forces[k], k + 1
        while j < n and forces[j] == f:
            j += 1
        xfrc[:2] = f
        mujoco.mj_step(model, data, j - k)
        k = j


@dataclass
class Push:
    """One push: a constant horizontal force on the pelvis over ``[t_start, t_start + T)``."""

    t_start: float
    duration: float
    force: np.ndarray  # (2,) world frame (N)
    delivered: float = 0.0  # impulse applied so far (N·s)

    @property
    def impulse(self) -> float:
        """Nominal impulse (N·s)."""
        return float(np.hypot(*self.force)) * self.duration


class PushSchedule:
    """Random pushes: impulse, direction (heading frame) and interval from the config."""

    def __init__(self, config: PerturbationConfig) -> None:
        self.config = config
        self.current: Push | None = None
        self.next_time = math.inf
        self.history: list[Push] = []

    def reset(self, rng: np.random.Generator, t0: float) -> None:
        cfg = self.config
        self.current = None
        self.history = []
        pushed = cfg.push and (cfg.push_probability >= 1.0 or rng.uniform() < cfg.push_probability)
        self.next_time = t0 + rng.uniform(*cfg.push_interval_range) if pushed else math.inf

    def force_at(self, t: float, dt: float, heading: float, rng: np.random.Generator) -> np.ndarray:
        """The pelvis force (2,) (N, world) for the physics step starting at ``t`` of length dt
        (read-only: copy it to keep it)."""
        cfg = self.config
        if self.current is None and t >= self.next_time:
            impulse = rng.uniform(*cfg.push_impulse_range)
            angle = heading + rng.uniform(*cfg.push_angle_range)
            f = impulse / cfg.push_duration
            self.current = Push(
                t, cfg.push_duration, np.array([f * math.cos(angle), f * math.sin(angle)])
            )
            self.history.append(self.current)
            self.next_time = t + cfg.push_duration + rng.uniform(*cfg.push_interval_range)
        push = self.current
        if push is None:
            return _NO_FORCE
        end = push.t_start + push.duration - 1e-12
        if t >= end:
            self.current = None
            return _NO_FORCE
        push.delivered += float(np.hypot(*push.force)) * dt
        if t + dt >= end:  # this is its last physics step: not active after it
            self.current = None
        return push.force

    def forces(
        self, times: list[float], dt: float, heading: float, rng: np.random.Generator
    ) -> list[tuple[float, float]]:
        """:meth:`force_at` for physics steps starting at each of ``times`` (s, increasing),
        as ``(fx, fy)`` tuples (N, world); no call per step while no push is on or due."""
        if self.current is None and times[-1] < self.next_time:
            return [(0.0, 0.0)] * len(times)
        return [tuple(self.force_at(t, dt, heading, rng).tolist()) for t in times]


def subtree_masses(model: mujoco.MjModel) -> NDArray[np.float64]:
    """``body_subtreemass`` recomputed from ``body_mass`` (what ``mj_setConst`` would give).

    MuJoCo's ``mj_comPos`` divides by ``body_subtreemass``, a compile-time constant: changing
    ``body_mass`` without it leaves ``subtree_com`` (the whole-robot CoM) wrong.
    """
    sub = np.array(model.body_mass, dtype=float)
    for i in range(model.nbody - 1, 0, -1):
        sub[model.body_parentid[i]] += sub[i]
    return sub


class DomainRandomizer:
    """Samples friction, link masses, torso mass and PD gains into the simulation model.

    Friction: the floor's and the sole geoms' sliding friction are both set to the sample (the
    G1 soles have a higher ``priority`` than the floor, so their friction is the one MuJoCo uses
    for a foot–floor contact; with the floor's alone the draw would have no effect).
    """

    def __init__(
        self, model: mujoco.MjModel, robot: LoadedRobot, config: PerturbationConfig
    ) -> None:
        self.model = model
        self.robot = robot
        self.config = config
        self._mass = model.body_mass.copy()
        self._subtree = model.body_subtreemass.copy()
        self._inertia = model.body_inertia.copy()
        self._friction = model.geom_friction.copy()
        self._gain = model.actuator_gainprm.copy()
        self._bias = model.actuator_biasprm.copy()
        self._torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
        self._friction_geoms = np.concatenate(
            [[robot.floor_geom_id], *[leg.contact_geom_ids for leg in robot.legs]]
        ).astype(np.int64)
        self.sample_info: dict[str, float] = {}

    def restore(self) -> None:
        m = self.model
        m.body_mass[:] = self._mass
        m.body_subtreemass[:] = self._subtree
        m.body_inertia[:] = self._inertia
        m.geom_friction[:] = self._friction
        m.actuator_gainprm[:] = self._gain
        m.actuator_biasprm[:] = self._bias

    def apply(self, rng: np.random.Generator) -> dict[str, float]:
        """Restore the nominal model, then randomize it if enabled; returns what was drawn."""
        self.restore()
        cfg = self.config
        info: dict[str, float] = {}
        if not cfg.randomize:
            self.sample_info = info
            return info
        m = self.model
        friction = rng.uniform(*cfg.friction_range)
        m.geom_friction[self._friction_geoms, 0] = friction
        scale = rng.uniform(*cfg.mass_scale_range, size=m.nbody)
        scale[0] = 1.0
        m.body_mass[:] = self._mass * scale
        m.body_inertia[:] = self._inertia * scale[:, None]
        extra = rng.uniform(*cfg.torso_mass_offset_range) if self._torso >= 0 else 0.0
        if self._torso >= 0:
            base = m.body_mass[self._torso]
            m.body_mass[self._torso] = max(base + extra, 0.1)
            m.body_inertia[self._torso] *= m.body_mass[self._torso] / base
        m.body_subtreemass[:] = subtree_masses(m)
        kp_scale = rng.uniform(*cfg.kp_scale_range)
        act = self.robot.leg_actuator_ids
        m.actuator_gainprm[act, 0] = self._gain[act, 0] * kp_scale
        m.actuator_biasprm[act, 1] = self._bias[act, 1] * kp_scale
        m.actuator_biasprm[act, 2] = self._bias[act, 2] * kp_scale
        info = {
            "friction": float(friction),
            "mass_scale_mean": float(scale[1:].mean()),
            "torso_mass_offset": float(extra),
            "kp_scale": float(kp_scale),
        }
        self.sample_info = info
        return info


class RoughTerrain:
    """A heightfield floor in place of the floor plane, regenerated per episode.

    The simulation model is recompiled from the robot's MJCF with the floor geom turned into a
    heightfield geom: it keeps the floor's geom id (``robot.floor_geom_id``, so the controller's
    contact sensing counts heightfield contacts as floor contacts) and every other id. The
    heights are smooth random bumps in ``[−amplitude, amplitude]`` (a cubic interpolation of
    uniform noise on a ``bump_spacing`` grid), flat (height 0) within ``flat_radius`` of the
    start and blended in over ``blend`` beyond it, so the robot starts standing on z = 0.

    Args:
        robot: the loaded robot (the nominal model is not touched).
        amplitude: peak bump height (m).
        half_extent: the heightfield covers ``[−half_extent, half_extent]²`` (m).
        resolution: grid spacing of the heightfield (m).
        bump_spacing: spacing of the random control points (m): the bumps' size.
        flat_radius, blend: the flat start area and its blend into the bumps (m).
    """

    NAME = "lipgym_terrain"

    def __init__(
        self,
        robot: LoadedRobot,
        amplitude: float,
        half_extent: float = 10.0,
        resolution: float = 0.05,
        bump_spacing: float = 0.4,
        flat_radius: float = 0.5,
        blend: float = 0.5,
    ) -> None:
        self.robot = robot
        self.amplitude = float(amplitude)
        self.n = 2 * math.ceil(half_extent / resolution) + 1
        self.half_extent = float(half_extent)
        self.size_z = max(2.0 * self.amplitude, 1e-4)
        self.base_z = 0.1
        self.bump_spacing = float(bump_spacing)
        self.flat_radius = float(flat_radius)
        self.blend = float(blend)
        self.model = self._compile()
        self.hfield_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_HFIELD, self.NAME)
        axis = np.linspace(-self.half_extent, self.half_extent, self.n)
        r = np.hypot(*np.meshgrid(axis, axis))  # rows: y, columns: x
        u = np.clip((r - self.flat_radius) / self.blend, 0.0, 1.0)
        self._mask = u * u * (3.0 - 2.0 * u)  # smoothstep: C¹ from flat to bumpy
        self.heights = np.zeros((self.n, self.n))

    def _compile(self) -> mujoco.MjModel:
        robot = self.robot
        spec = mujoco.MjSpec.from_file(str(robot.mjcf_path))
        floor = spec.geom(robot.spec.floor_geom)
        if floor is None:  # load_model added a plane as the last world geom: do the same
            floor = spec.worldbody.add_geom(
                name=robot.spec.floor_geom, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05]
            )
        n, h = self.n, self.half_extent
        spec.add_hfield(
            name=self.NAME,
            size=[h, h, self.size_z, self.base_z],
            nrow=n,
            ncol=n,
            userdata=np.zeros(n * n).tolist(),
        )
        floor.type = mujoco.mjtGeom.mjGEOM_HFIELD
        floor.hfieldname = self.NAME
        floor.pos = [0.0, 0.0, -self.amplitude]  # data 0.5 ↔ z = 0 when amplitude > 0
        model = spec.compile()
        apply_gains(model, robot)
        nominal = robot.model
        same = (
            model.ngeom == nominal.ngeom
            and model.nbody == nominal.nbody
            and model.nq == nominal.nq
            and model.nu == nominal.nu
            and np.array_equal(model.geom_bodyid, nominal.geom_bodyid)
            and np.array_equal(model.body_mass, nominal.body_mass)
            and np.array_equal(model.actuator_gainprm, nominal.actuator_gainprm)
            and np.array_equal(model.actuator_biasprm, nominal.actuator_biasprm)
            and np.array_equal(model.geom_friction, nominal.geom_friction)
            and int(model.geom_type[robot.floor_geom_id]) == int(mujoco.mjtGeom.mjGEOM_HFIELD)
        )
        if not same:
            raise RuntimeError("the heightfield model does not match the robot's model")
        # the heightfield's bounding box would set the visual scale of the whole scene
        model.stat.extent = nominal.stat.extent
        model.stat.center[:] = nominal.stat.center
        return model

    def regenerate(self, rng: np.random.Generator) -> None:
        """New random bumps into ``model.hfield_data`` (renderers must re-upload it)."""
        from scipy.ndimage import map_coordinates

        a = self.amplitude
        if a > 0:
            k = max(2, math.ceil(2 * self.half_extent / self.bump_spacing) + 1)
            coarse = rng.uniform(-1.0, 1.0, size=(k, k))
            idx = np.linspace(0.0, k - 1.0, self.n)
            rows, cols = np.meshgrid(idx, idx, indexing="ij")
            fine = map_coordinates(coarse, [rows, cols], order=3, mode="nearest")
            fine *= self._mask
            peak = float(np.max(np.abs(fine)))
            self.heights = a * fine / peak if peak > 0 else np.zeros_like(fine)
        else:
            self.heights = np.zeros((self.n, self.n))
        data = (self.heights + a) / self.size_z
        self.model.hfield_data[:] = np.clip(data, 0.0, 1.0).ravel()

    def height(self, x: float, y: float) -> float:
        """Terrain height at the world point (x, y) (m), bilinear like MuJoCo's triangles
        (exact at the grid nodes)."""
        step = 2 * self.half_extent / (self.n - 1)
        c = min(max((x + self.half_extent) / step, 0.0), self.n - 1.0)
        r = min(max((y + self.half_extent) / step, 0.0), self.n - 1.0)
        c0, r0 = min(int(c), self.n - 2), min(int(r), self.n - 2)
        fc, fr = c - c0, r - r0
        h = self.heights
        return float(
            (1 - fr) * ((1 - fc) * h[r0, c0] + fc * h[r0, c0 + 1])
            + fr * ((1 - fc) * h[r0 + 1, c0] + fc * h[r0 + 1, c0 + 1])
        )
