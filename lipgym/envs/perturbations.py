"""Pushes at the pelvis and per-episode domain randomization of the simulated model.

The controller keeps the *nominal* model (its IK, feed-forward and CoM estimate); only the
simulation's copy is randomized, so randomization is a real model mismatch for the prior.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from lipgym.envs.config import PerturbationConfig
from lipgym.robots import LoadedRobot

__all__ = ["DomainRandomizer", "Push", "PushSchedule"]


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
        self.current = None
        self.history = []
        self.next_time = (
            t0 + rng.uniform(*self.config.push_interval_range) if self.config.push else math.inf
        )

    def force_at(self, t: float, dt: float, heading: float, rng: np.random.Generator) -> np.ndarray:
        """The pelvis force (2,) (N, world) for the physics step starting at ``t`` of length dt."""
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
            return np.zeros(2)
        if t >= push.t_start + push.duration - 1e-12:
            self.current = None
            return np.zeros(2)
        push.delivered += float(np.hypot(*push.force)) * dt
        return push.force


class DomainRandomizer:
    """Samples friction, link masses, torso mass and PD gains into the simulation model."""

    def __init__(
        self, model: mujoco.MjModel, robot: LoadedRobot, config: PerturbationConfig
    ) -> None:
        self.model = model
        self.robot = robot
        self.config = config
        self._mass = model.body_mass.copy()
        self._inertia = model.body_inertia.copy()
        self._friction = model.geom_friction.copy()
        self._gain = model.actuator_gainprm.copy()
        self._bias = model.actuator_biasprm.copy()
        self._torso = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "torso_link")
        self.sample_info: dict[str, float] = {}

    def restore(self) -> None:
        m = self.model
        m.body_mass[:] = self._mass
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
        m.geom_friction[self.robot.floor_geom_id, 0] = friction
        scale = rng.uniform(*cfg.mass_scale_range, size=m.nbody)
        scale[0] = 1.0
        m.body_mass[:] = self._mass * scale
        m.body_inertia[:] = self._inertia * scale[:, None]
        extra = rng.uniform(*cfg.torso_mass_offset_range) if self._torso >= 0 else 0.0
        if self._torso >= 0:
            base = m.body_mass[self._torso]
            m.body_mass[self._torso] = max(base + extra, 0.1)
            m.body_inertia[self._torso] *= m.body_mass[self._torso] / base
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
