"""Design (Sec. V): basis steps, linear constraints, the 3-step example of Fig. 9."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lipgym.lip import (
    DesignProblem,
    PiecewisePolynomial,
    basis_step,
    boundedness_residual,
    gait_basis,
    omega_from_height,
    three_step_rest_to_rest_alpha,
)

OMEGA = omega_from_height(0.8)
STARTS = (0.6, 1.4, 2.2)
T_DS = 0.2


def fig9(distance=0.3, kind="quintic"):
    prob = DesignProblem(gait_basis(STARTS, T_DS, kind=kind), OMEGA, com0=0.0)
    prob.boundedness(vel0=0.0).com_velocity(STARTS[-1] + T_DS, 0.0).total_distance(distance)
    return prob.solve()


def test_basis_step_is_held():
    u = basis_step(0.5, 0.2)
    assert u(0.0) == 0.0 and u(0.6) == pytest.approx(0.5) and u(0.7) == 1.0 and u(50.0) == 1.0


def test_fig9_backward_forward_backward():
    sol = fig9()
    assert sol.method == "exact"
    assert sol.max_residual < 1e-12
    a = sol.alpha
    assert a[0] < 0 < a[1] and a[2] < 0
    assert a.sum() == pytest.approx(0.3)
    z = sol.zmp
    assert z(1.0) < 0 < z(2.0) and z(3.0) == pytest.approx(0.3)
    assert z(1.0) < z(1.9) and z(2.0) > z(3.0)
    # the plan starts at rest at the origin and stops at rest at L
    plan = sol.plan
    assert plan.position(0.0) == 0.0
    assert abs(plan.velocity(0.0)) < 1e-12
    t_f = STARTS[-1] + T_DS
    assert abs(plan.velocity(t_f)) < 1e-12
    np.testing.assert_allclose(plan.position(np.array([t_f, 5.0, 50.0])), 0.3, atol=1e-12)


@pytest.mark.parametrize("kind", ["cubic", "quintic"])
def test_fig9_alpha_matches_closed_form(kind):
    np.testing.assert_allclose(
        fig9(kind=kind).alpha, three_step_rest_to_rest_alpha(STARTS, OMEGA, 0.3), rtol=1e-10
    )


@given(
    st.lists(st.floats(0.3, 1.0), min_size=3, max_size=3),
    st.floats(2.5, 6.0),
    st.floats(-1.0, 1.0),
)
def test_closed_form_for_random_timing(gaps, omega, distance):
    starts = np.cumsum(gaps)
    prob = DesignProblem(gait_basis(starts, 0.2), omega, com0=0.0)
    sol = prob.boundedness(0.0).com_velocity(starts[-1] + 0.2, 0.0).total_distance(distance)
    sol = sol.solve()
    np.testing.assert_allclose(
        sol.alpha, three_step_rest_to_rest_alpha(starts, omega, distance), rtol=1e-8, atol=1e-12
    )


def test_boundedness_from_a_moving_state():
    """Eq. (23): the designed plan starts at the actual CoM position AND velocity."""
    prob = DesignProblem(gait_basis([0.4, 1.2, 2.0], T_DS), OMEGA, com0=0.02, offset=0.0)
    sol = prob.boundedness(vel0=0.15).total_distance(0.5).com_position(2.2, 0.5).solve()
    assert sol.method == "exact"
    assert sol.plan.position(0.0) == pytest.approx(0.02)
    assert sol.plan.velocity(0.0) == pytest.approx(0.15, abs=1e-12)
    assert sol.plan.position(2.2) == pytest.approx(0.5, abs=1e-12)
    assert abs(boundedness_residual(0.02, 0.15, sol.zmp, OMEGA)) < 1e-12


def test_underdetermined_is_least_norm_and_overdetermined_reports_residual():
    basis = gait_basis([0.4, 1.2, 2.0, 2.8], T_DS)
    under = DesignProblem(basis, OMEGA, com0=0.0).boundedness(0.0).total_distance(0.4).solve()
    assert under.method == "least-norm"
    assert under.max_residual < 1e-12
    A = np.vstack([[p.xu0 for p in DesignProblem(basis, OMEGA, 0.0)._basis_plans], np.ones(4)])
    np.testing.assert_allclose(under.alpha, np.linalg.pinv(A) @ [0.0, 0.4], atol=1e-12)
    over = (
        DesignProblem(gait_basis([0.4], T_DS), OMEGA, com0=0.0)
        .total_distance(0.4)
        .total_distance(0.2)
        .solve()
    )
    assert over.method == "least-squares"
    assert over.alpha[0] == pytest.approx(0.3)
    np.testing.assert_allclose(over.residual, [-0.1, 0.1], atol=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match="basis"):
        DesignProblem([], OMEGA, com0=0.0)
    with pytest.raises(ValueError, match="same t0"):
        DesignProblem([basis_step(0.5, 0.2), basis_step(0.5, 0.2, t0=0.1)], OMEGA, 0.0)
    with pytest.raises(ValueError, match="at least one constraint"):
        DesignProblem(gait_basis([0.5], 0.2), OMEGA, 0.0).solve()
    with pytest.raises(ValueError, match="three strictly increasing"):
        three_step_rest_to_rest_alpha([0.5, 0.4, 1.0], OMEGA, 0.3)
    with pytest.raises(ValueError, match="t must be"):
        DesignProblem(gait_basis([0.5], 0.2), OMEGA, 0.0).com_position(-1.0, 0.0)
    with pytest.raises(ValueError, match="offset"):
        DesignProblem(gait_basis([0.5], 0.2), OMEGA, 0.0, PiecewisePolynomial.constant(0, 1.0))
