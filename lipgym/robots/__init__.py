"""Robots layer: find Menagerie models, describe them (:class:`RobotSpec`), load them in MuJoCo."""

from lipgym.robots.assets import (
    ENV_VAR,
    PACKAGE_NAME,
    ModelNotFoundError,
    find_menagerie,
    resolve_mjcf,
)
from lipgym.robots.g1 import G1
from lipgym.robots.model import (
    LegIds,
    LoadedRobot,
    apply_gains,
    foot_tilt,
    load_model,
    reset_to_crouch,
    solve_crouch,
)
from lipgym.robots.spec import LEGS, RobotSpec, SoleFrame, sole_frame_from_spheres
from lipgym.robots.swing_gain import leg_body_ids, swing_zmp_gain

__all__ = [
    "ENV_VAR",
    "G1",
    "LEGS",
    "PACKAGE_NAME",
    "LegIds",
    "LoadedRobot",
    "ModelNotFoundError",
    "RobotSpec",
    "SoleFrame",
    "apply_gains",
    "find_menagerie",
    "foot_tilt",
    "leg_body_ids",
    "load_model",
    "reset_to_crouch",
    "resolve_mjcf",
    "sole_frame_from_spheres",
    "solve_crouch",
    "swing_zmp_gain",
]
