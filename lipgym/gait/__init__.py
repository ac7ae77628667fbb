"""Gait layer: footsteps → ZMP reference → bounded 2-D CoM plan, swing feet, contact schedule."""

from lipgym.gait.cadence import StepTiming, UnplannableCommand, check_plannable, step_timing
from lipgym.gait.config import Command, GaitConfig
from lipgym.gait.footsteps import LEFT, RIGHT, Footstep, PathPose, next_footstep
from lipgym.gait.plan import GaitPlanner, GaitReference, WalkingPlan
from lipgym.gait.swing import SwingTrajectory

__all__ = [
    "LEFT",
    "RIGHT",
    "Command",
    "Footstep",
    "GaitConfig",
    "GaitPlanner",
    "GaitReference",
    "PathPose",
    "StepTiming",
    "SwingTrajectory",
    "UnplannableCommand",
    "WalkingPlan",
    "check_plannable",
    "next_footstep",
    "step_timing",
]
