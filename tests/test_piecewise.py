"""PiecewisePolynomial: construction, evaluation, builders, algebra."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import piecewise_polynomials
from hypothesis import given
from hypothesis import strategies as st

from lipgym.lip import PiecewisePolynomial
from lipgym.lip.polynomial import taylor_shift


def test_public_example():
    zmp = PiecewisePolynomial(breaks=[0.0, 0.5], coeffs=[[0.0], [1.0]])
    assert zmp(0.0) == 0.0
    assert zmp(0.4999) == 0.0
    assert zmp(0.5) == 1.0
    assert zmp(100.0) == 1.0
    np.testing.assert_array_equal(zmp(np.array([0.1, 0.6])), [0.0, 1.0])


def test_local_time_lowest_degree_first():
    p = PiecewisePolynomial([1.0, 2.0], [[1.0, 2.0, 3.0], [0.0, -1.0]])
    t = 1.5
    assert p(t) == pytest.approx(1 + 2 * 0.5 + 3 * 0.25)
    assert p(4.0) == pytest.approx(-2.0)


@pytest.mark.parametrize(
    ("breaks", "coeffs", "match"),
    [
        ([0.0, 0.0], [[0], [1]], "strictly increasing"),
        ([0.0, 1.0, 0.5], [[0], [1], [2]], "strictly increasing"),
        ([0.0, 1.0], [[0]], "one row per break"),
        ([0.0, np.nan], [[0], [1]], "breaks must be finite"),
        ([0.0, 1.0], [[0], [np.inf]], "coeffs must be finite"),
        ([], [], "breaks"),
    ],
)
def test_bad_construction(breaks, coeffs, match):
    with pytest.raises(ValueError, match=match):
        PiecewisePolynomial(breaks, coeffs)


def test_before_t0_raises():
    p = PiecewisePolynomial.constant(1.0, t0=0.5)
    with pytest.raises(ValueError, match="t must be >= t0"):
        p(0.4)
    with pytest.raises(ValueError, match="t must be >= t0"):
        p(np.array([0.6, 0.4]))
    with pytest.raises(ValueError, match="NaN"):
        p(np.array([np.nan]))


@given(piecewise_polynomials(), st.lists(st.floats(0.0, 6.0), min_size=1, max_size=20))
def test_vectorised_equals_scalar(p, offsets):
    t = p.t0 + np.asarray(offsets)
    vec = p(t)
    assert vec.shape == t.shape
    np.testing.assert_array_equal(vec, [p(float(x)) for x in t])
    np.testing.assert_array_equal(p(t.reshape(-1, 1)).ravel(), vec)


@given(piecewise_polynomials(max_degree=5, tail_degree=3))
def test_derivative_matches_finite_difference(p):
    d1, d2 = p.derivative(), p.derivative(2)
    mids = np.append(p.breaks[:-1] + np.diff(p.breaks) / 2, p.breaks[-1] + 0.5)
    h = 1e-5
    fd = (p(mids + h) - p(mids - h)) / (2 * h)
    np.testing.assert_allclose(d1(mids), fd, atol=1e-6)
    np.testing.assert_allclose(p(mids, derivative=2), d2(mids))


def test_builders():
    assert PiecewisePolynomial.step(0.5, 0.1, 0.3)(0.7) == pytest.approx(0.3)
    r = PiecewisePolynomial.ramp(2.0, value0=1.0, t_start=1.0)
    assert r(0.5) == 1.0 and r(2.0) == pytest.approx(3.0)
    for kind in ("cubic", "quintic"):
        tr = PiecewisePolynomial.transfer(1.0, 1.4, before=-0.2, after=0.3, kind=kind, t0=0.0)
        assert tr(0.0) == pytest.approx(-0.2) and tr(1.0) == pytest.approx(-0.2)
        assert tr(1.2) == pytest.approx(0.05)
        assert tr(1.4) == pytest.approx(0.3) and tr(9.0) == pytest.approx(0.3)
        d = tr.derivative()
        # zero end slopes, continuous at both ends
        assert d(1.0) == pytest.approx(0.0, abs=1e-12)
        assert d(np.nextafter(1.4, 0)) == pytest.approx(0.0, abs=1e-9)
        assert tr(np.nextafter(1.4, 0)) == pytest.approx(0.3, abs=1e-9)
    with pytest.raises(ValueError, match="kind"):
        PiecewisePolynomial.transfer(0.0, 1.0, kind="septic")
    with pytest.raises(ValueError, match="t_end"):
        PiecewisePolynomial.transfer(1.0, 1.0)


def test_from_levels_matches_sum_of_transfers():
    levels = [0.0, 0.2, -0.1, 0.4]
    starts = [0.5, 0.7, 1.6]  # the first two transfers abut: no zero-length hold in between
    p = PiecewisePolynomial.from_levels(levels, starts, 0.2, t0=0.0)
    assert np.all(np.diff(p.breaks) > 0)
    ref = PiecewisePolynomial.constant(0.0)
    for i, s in enumerate(starts):
        ref = ref + PiecewisePolynomial.transfer(s, s + 0.2, 0.0, levels[i + 1] - levels[i], t0=0.0)
    t = np.linspace(0, 3, 301)
    np.testing.assert_allclose(p(t), ref(t), atol=1e-12)
    jumps = PiecewisePolynomial.from_levels(levels, starts, 0.0)
    assert jumps(0.69) == pytest.approx(0.2) and jumps(0.71) == pytest.approx(-0.1)
    with pytest.raises(ValueError, match="overlap"):
        PiecewisePolynomial.from_levels(levels, [0.5, 0.6, 1.6], 0.2)
    with pytest.raises(ValueError, match="one more entry"):
        PiecewisePolynomial.from_levels(levels, starts[:2], 0.2)


@given(piecewise_polynomials(), piecewise_polynomials(), st.floats(-3, 3))
def test_linearity(p, q, k):
    q = PiecewisePolynomial(np.append(p.t0, q.breaks[1:] - q.t0 + p.t0), q.coeffs)
    t = p.t0 + np.linspace(0, 5, 57)
    np.testing.assert_allclose((p + q)(t), p(t) + q(t), atol=1e-9)
    np.testing.assert_allclose((k * p - q)(t), k * p(t) - q(t), atol=1e-9)
    np.testing.assert_allclose((p * q)(t), p(t) * q(t), atol=1e-8)
    np.testing.assert_allclose((p + 2.0)(t), p(t) + 2.0)


def test_sum_needs_common_start():
    a = PiecewisePolynomial.constant(1.0, t0=0.0)
    b = PiecewisePolynomial.constant(1.0, t0=1.0)
    with pytest.raises(ValueError, match="same t0"):
        a + b
    c = a + b.pad_before(0.0)
    assert c(0.5) == 1.0 and c(1.5) == 2.0


@given(
    st.lists(st.floats(-2, 2), min_size=1, max_size=6),
    st.floats(-1.5, 1.5),
    st.floats(-1, 1),
)
def test_taylor_shift(c, d, x):
    shifted = taylor_shift(np.array([c]), np.array([d]))[0]
    lhs = sum(ck * (x + d) ** k for k, ck in enumerate(c))
    rhs = sum(ck * x**k for k, ck in enumerate(shifted))
    assert lhs == pytest.approx(rhs, abs=1e-9)


@given(
    st.lists(
        st.lists(st.floats(-1e3, 1e3) | st.sampled_from([0.0, -0.0]), min_size=6, max_size=6),
        min_size=1,
        max_size=8,
    ),
    st.data(),
    st.integers(1, 6),
)
def test_taylor_shift_sums_in_a_fixed_order(rows, data, n_k):
    """Every coefficient is ``(C(k, m) d^(k−m)) c_k`` summed over k = m, m+1, … from +0.0,
    bit for bit: the order the plans' bits (and the env's transitions) depend on. (The powers
    ``d^j`` are NumPy's, whose ``power`` may differ from ``math.pow`` in the last bit.)"""
    from math import comb

    c = np.array(rows)[:, :n_k]
    d = np.array(data.draw(st.lists(st.floats(-2, 2), min_size=len(c), max_size=len(c))))
    powers = d[:, None] ** np.arange(n_k)
    out = taylor_shift(c, d)
    for r in range(len(c)):
        for m in range(n_k):
            want = 0.0
            for k in range(m, n_k):
                want += (comb(k, m) * float(powers[r, k - m])) * float(c[r, k])
            assert np.float64(want).tobytes() == out[r, m].tobytes(), (r, m, want, out[r, m])


@given(piecewise_polynomials(), piecewise_polynomials(), st.floats(-3, 3))
def test_difference_and_scaling_are_the_sum_and_product_bit_for_bit(a, b, k):
    """``a - b`` is ``a + (-b)`` and ``a * k`` the coefficients times k, to the bit (the plans
    are built with both)."""
    b = PiecewisePolynomial(np.concatenate([[a.t0], b.breaks[1:] - b.t0 + a.t0]), b.coeffs)
    d, s = a - b, a + (-b)
    assert d.breaks.tobytes() == s.breaks.tobytes()
    assert d.coeffs.tobytes() == s.coeffs.tobytes()
    assert (a * k).coeffs.tobytes() == (a.coeffs * k).tobytes()


@given(piecewise_polynomials())
def test_refine_keeps_values(p):
    extra = p.t0 + np.array([0.123, 0.777, 2.5])
    r = p.refine(extra)
    t = p.t0 + np.linspace(0, 4, 41)
    np.testing.assert_allclose(r(t), p(t), atol=1e-10)
    assert r.n_pieces >= p.n_pieces
    # the pieces that keep their start keep their coefficients exactly; no new break: itself
    kept = np.isin(r.breaks, p.breaks)
    np.testing.assert_array_equal(r.coeffs[kept, : p.coeffs.shape[1]], p.coeffs)
    assert p.refine(p.breaks[1:]) is p


def test_from_levels_with_one_duration_each():
    p = PiecewisePolynomial.from_levels([0.0, 1.0, -1.0], [0.5, 2.0], [0.8, 0.2], kind="cubic")
    assert p(0.9) == pytest.approx(0.5) and p(2.1) == pytest.approx(0.0)
    assert p(1.3) == 1.0 and p(2.2) == -1.0
    with pytest.raises(ValueError, match="transfer_duration"):
        PiecewisePolynomial.from_levels([0.0, 1.0, 2.0], [0.5, 2.0], [0.8, 0.0])


@given(piecewise_polynomials(), st.floats(0.0, 3.0))
def test_restrict(p, dt):
    t_start = p.t0 + dt
    r = p.restrict(t_start)
    assert r.t0 == t_start
    t = t_start + np.linspace(0, 3, 31)
    np.testing.assert_allclose(r(t), p(t), atol=1e-10)
    with pytest.raises(ValueError, match="t must be >= t0"):
        r(t_start - 0.1)
