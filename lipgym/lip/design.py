"""Simultaneous ZMP/CoM design with the boundedness constraint as a tool (Sec. V).

A gait is a sum of basis steps of unknown amplitudes ``α_i`` (the step lengths),

    x_zmp(t) = z_init + Σ_i α_i U_i(t),                                            (21)

where ``U_i`` is the *held* unit step: 0 before the double support of step ``i``, a smooth
polynomial transfer from 0 to 1 during it, and 1 afterwards ("constant single support,
polynomial double support", Fig. 8). Eq. (21) literally writes the last term as ``α_N u_b(t − t_N)``
without the Heaviside step, which would bring the ZMP back to ``z_init`` after the last step; that
contradicts eq. (24), where ``Σ α_i = L`` is the distance walked. Here every step, the last one
included, holds its level to +∞.

Every CoM quantity of the bounded plan that starts at the actual CoM position ``com0`` (eq. 18)
is affine in ``α`` by linearity (eq. 27): the plan is
``Σ α_i B[U_i; com0=0] + B[z_init; com0]`` with ``B`` the bounded solution. So each constraint
below is one linear row ``r·α = b``:

- boundedness for the current CoM position and velocity, eq. (23):
  ``com0 + vel0/ω = Σ a_i α_i + x_u*(t0; z_init)``, with ``a_i = x_u*(t0; U_i)`` (22);
- total distance, eq. (24): ``Σ α_i = L``;
- CoM position or velocity at chosen instants, eq. (25)–(27).

Square systems are solved exactly; underdetermined ones by the least-norm solution and
overdetermined ones in the least-squares sense, with the residual reported.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lipgym.lip.bounded import BoundedCoM
from lipgym.lip.pendulum import check_omega
from lipgym.lip.piecewise import PiecewisePolynomial

__all__ = [
    "DesignProblem",
    "DesignSolution",
    "basis_step",
    "gait_basis",
    "three_step_rest_to_rest_alpha",
]


def basis_step(
    t_start: float, duration: float, t0: float = 0.0, kind: str = "quintic"
) -> PiecewisePolynomial:
    """The held unit step ``U(t − t_start)``: 0, a smooth transfer on the double support, 1.

    Args:
        t_start: start of the double support (s), ``>= t0``.
        duration: double-support duration (s), > 0.
        t0: where the plan starts (s).
        kind: transfer polynomial, ``"cubic"`` or ``"quintic"`` (zero slopes at both ends, so the
            ZMP is C¹ and the CoM C³ across the phases).
    """
    return PiecewisePolynomial.transfer(t_start, t_start + duration, 0.0, 1.0, kind=kind, t0=t0)


def gait_basis(
    transfer_starts: Sequence[float], duration: float, t0: float = 0.0, kind: str = "quintic"
) -> list[PiecewisePolynomial]:
    """One :func:`basis_step` per step, all defined from ``t0``."""
    return [basis_step(s, duration, t0=t0, kind=kind) for s in transfer_starts]


def three_step_rest_to_rest_alpha(
    transfer_starts: Sequence[float], omega: float, distance: float
) -> NDArray[np.float64]:
    """Closed-form step lengths of the paper's 3-step example (Fig. 9), from rest to rest.

    Constraints: start at rest at the initial ZMP (``com0 = z_init``, ``vel0 = 0``), boundedness
    (23), total distance ``Σα = L`` (24), and zero CoM velocity at the end ``t_f`` of the last
    transfer. With ``t0 = 0``, transfers at ``s_1 < s_2 < s_3`` of one shape ``U``:

    * boundedness: ``x_u*(0; U_i) = e^{−ω s_i} x_u*(0; U)``, so ``Σ α_i e^{−ω s_i} = 0``;
    * final velocity: after ``t_f`` the ZMP is constant, ``x_u* = L``, so ``ẋ_c(t_f) = 0`` iff
      ``x_s(t_f) = L``. The zero-state response of (13) to ``U_i`` at ``t_f`` is
      ``1 − e^{−ω (t_f − s_i)} m_U`` with ``m_U`` the same for every step, and ``x_s(0) = 0`` by the
      boundedness, so the condition is ``Σ α_i e^{ω s_i} = 0``.

    The system does not depend on the transfer shape; by Cramer's rule (the cross product of the
    two exponential rows), with ``σ_1 = sinh ω(s_3 − s_2)``, ``σ_2 = −sinh ω(s_3 − s_1)``,
    ``σ_3 = sinh ω(s_2 − s_1)``:

        α_i = L σ_i / (σ_1 + σ_2 + σ_3).

    Since sinh is superadditive on (0, ∞), ``Σσ < 0``: ``α_1, α_3`` have the sign opposite to ``L``
    and ``α_2`` the sign of ``L`` — backward, forward, backward, as in Fig. 9.
    """
    s = np.asarray(transfer_starts, dtype=float)
    if s.shape != (3,) or not np.all(np.diff(s) > 0):
        raise ValueError("transfer_starts must be three strictly increasing times")
    omega = check_omega(omega)
    sig = np.array(
        [
            math.sinh(omega * (s[2] - s[1])),
            -math.sinh(omega * (s[2] - s[0])),
            math.sinh(omega * (s[1] - s[0])),
        ]
    )
    return float(distance) * sig / sig.sum()


@dataclass(frozen=True)
class DesignSolution:
    """Result of :meth:`DesignProblem.solve`.

    Attributes:
        alpha: basis amplitudes (m), shape (N,).
        residual: ``A α − b`` for every constraint row (m or m/s), shape (n_constraints,).
        method: ``"exact"``, ``"least-norm"`` or ``"least-squares"``.
        rank: rank of the constraint matrix.
        zmp: the designed ZMP reference.
        plan: its bounded CoM plan from ``com0`` (eq. 18).
        constraints: a label per row, in the order they were added.
    """

    alpha: NDArray[np.float64]
    residual: NDArray[np.float64]
    method: str
    rank: int
    zmp: PiecewisePolynomial
    plan: BoundedCoM
    constraints: tuple[str, ...]

    @property
    def max_residual(self) -> float:
        return float(np.max(np.abs(self.residual))) if self.residual.size else 0.0


class DesignProblem:
    """Linear constraints on the amplitudes of a ZMP basis (Sec. V-A, V-B).

    Args:
        basis: the basis functions ``U_i`` (m per unit amplitude), all starting at the same t0.
        omega: LIP natural frequency (1/s).
        com0: actual CoM position at ``t0`` (m); the plan starts there (eq. 18, 26).
        offset: the part of the ZMP that is not designed (default 0), e.g. ``z_init``.

    Add constraints with the methods (each returns ``self``), then :meth:`solve`.
    """

    def __init__(
        self,
        basis: Sequence[PiecewisePolynomial],
        omega: float,
        com0: float,
        offset: PiecewisePolynomial | float = 0.0,
    ) -> None:
        if len(basis) == 0:
            raise ValueError("basis must hold at least one function")
        self._omega = check_omega(omega)
        t0 = basis[0].t0
        if any(b.t0 != t0 for b in basis):
            raise ValueError("all basis functions must start at the same t0")
        if not isinstance(offset, PiecewisePolynomial):
            offset = PiecewisePolynomial.constant(float(offset), t0=t0)
        if offset.t0 != t0:
            raise ValueError(f"offset must start at the basis t0 = {t0}, got {offset.t0}")
        com0 = float(com0)
        if not math.isfinite(com0):
            raise ValueError(f"com0 must be finite, got {com0}")
        self._basis = list(basis)
        self._offset = offset
        self._com0 = com0
        self._t0 = t0
        self._basis_plans = [BoundedCoM(b, self._omega, com0=0.0) for b in self._basis]
        self._offset_plan = BoundedCoM(offset, self._omega, com0=com0)
        self._rows: list[NDArray[np.float64]] = []
        self._rhs: list[float] = []
        self._labels: list[str] = []

    @property
    def n_unknowns(self) -> int:
        return len(self._basis)

    def _affine(self, quantity: str, t: float) -> tuple[NDArray[np.float64], float]:
        if not t >= self._t0:
            raise ValueError(f"t must be >= t0 = {self._t0}, got {t}")
        get = {
            "position": BoundedCoM.position,
            "velocity": BoundedCoM.velocity,
            "divergent": BoundedCoM.divergent,
        }[quantity]
        row = np.array([get(p, t) for p in self._basis_plans])
        return row, float(get(self._offset_plan, t))

    def _add(self, row: NDArray[np.float64], rhs: float, label: str) -> DesignProblem:
        self._rows.append(np.asarray(row, dtype=float))
        self._rhs.append(float(rhs))
        self._labels.append(label)
        return self

    def boundedness(self, vel0: float) -> DesignProblem:
        """Eq. (23): the plan also starts at the actual CoM velocity ``vel0`` (m/s)."""
        row, const = self._affine("divergent", self._t0)
        target = self._com0 + float(vel0) / self._omega
        return self._add(row, target - const, f"boundedness(vel0={vel0})")

    def total_distance(self, distance: float) -> DesignProblem:
        """Eq. (24): ``Σ α_i = L`` (m)."""
        return self._add(np.ones(self.n_unknowns), float(distance), f"distance={distance}")

    def com_position(self, t: float, value: float) -> DesignProblem:
        """Eq. (25)–(27): ``x_c(t) = value`` (m)."""
        row, const = self._affine("position", float(t))
        return self._add(row, float(value) - const, f"com_position(t={t})={value}")

    def com_velocity(self, t: float, value: float) -> DesignProblem:
        """``ẋ_c(t) = value`` (m/s), the velocity analogue of eq. (25)."""
        row, const = self._affine("velocity", float(t))
        return self._add(row, float(value) - const, f"com_velocity(t={t})={value}")

    def matrix(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The constraint system ``A α = b`` as arrays (n_constraints × N, n_constraints)."""
        if not self._rows:
            raise ValueError("add at least one constraint before solving")
        return np.vstack(self._rows), np.asarray(self._rhs)

    def solve(self) -> DesignSolution:
        """Solve exactly if square and regular; else least-norm / least-squares (reported)."""
        A, b = self.matrix()
        rank = int(np.linalg.matrix_rank(A))
        n_c, n_u = A.shape
        if n_c == n_u and rank == n_u:
            alpha = np.linalg.solve(A, b)
            method = "exact"
        else:
            alpha = np.linalg.lstsq(A, b, rcond=None)[0]
            method = "least-norm" if rank == n_c < n_u else "least-squares"
        zmp = self._offset
        for a, u in zip(alpha, self._basis, strict=True):
            zmp = zmp + float(a) * u
        plan = BoundedCoM(zmp, self._omega, com0=self._com0)
        return DesignSolution(
            alpha=alpha,
            residual=A @ alpha - b,
            method=method,
            rank=rank,
            zmp=zmp,
            plan=plan,
            constraints=tuple(self._labels),
        )
