"""The seed paper's math: stable inversion of the Linear Inverted Pendulum (numpy/scipy only).

- :class:`PiecewisePolynomial` — ZMP references (any degree, jumps, a final ramp).
- :class:`BoundedCoM` — the closed-form bounded CoM trajectory, eq. (11)–(18).
- :class:`FinalValueCoM` — the final-value solution of Sec. IV-A, for comparison (Fig. 5).
- :func:`boundedness_constraint`, :func:`capture_point` — eq. (16), (20).
- :func:`swing_foot_compensation` — a known extra ZMP term by linearity, eq. (19).
- :class:`DesignProblem` — simultaneous ZMP/CoM design with linear constraints, Sec. V.
- :class:`PreviewController` — Kajita's preview control, the classic baseline (Sec. IV-D).
"""

from lipgym.lip.bounded import BoundedCoM
from lipgym.lip.capture import boundedness_constraint, boundedness_residual
from lipgym.lip.compensation import compensated_plan, multibody_zmp, swing_foot_compensation
from lipgym.lip.design import (
    DesignProblem,
    DesignSolution,
    basis_step,
    gait_basis,
    three_step_rest_to_rest_alpha,
)
from lipgym.lip.final_value import FinalValueCoM
from lipgym.lip.pendulum import (
    GRAVITY,
    capture_point,
    com_from_components,
    convergent_component,
    divergent_component,
    omega_from_height,
)
from lipgym.lip.piecewise import PiecewisePolynomial
from lipgym.lip.preview import PreviewController

__all__ = [
    "GRAVITY",
    "BoundedCoM",
    "DesignProblem",
    "DesignSolution",
    "FinalValueCoM",
    "PiecewisePolynomial",
    "PreviewController",
    "basis_step",
    "boundedness_constraint",
    "boundedness_residual",
    "capture_point",
    "com_from_components",
    "compensated_plan",
    "convergent_component",
    "divergent_component",
    "gait_basis",
    "multibody_zmp",
    "omega_from_height",
    "swing_foot_compensation",
    "three_step_rest_to_rest_alpha",
]
