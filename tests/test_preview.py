"""Tests for the Kajita 2003 ZMP preview controller (lipgym.lip.preview)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import quad

from lipgym.lip.preview import PreviewController

DT = 0.005
H = 0.8
G = 9.81
OMEGA = math.sqrt(G / H)
STEP = 0.1


def _step_reference(t_rest: float, t_total: float) -> tuple[np.ndarray, np.ndarray]:
    """0 m until ``t_rest``, then ``STEP`` m; sampled at DT from 0 to t_total (exclusive)."""
    n = round(t_total / DT)
    t = DT * np.arange(n)
    k_step = round(t_rest / DT)
    ref = np.zeros(n)
    ref[k_step:] = STEP
    return t, ref


@pytest.fixture(scope="module")
def step_run() -> dict[str, np.ndarray]:
    _, ref = _step_reference(1.5, 5.0)
    out = PreviewController(DT, H, 1.6).simulate(ref)
    out["ref"] = ref
    out["k_step"] = np.array(round(1.5 / DT))
    return out


# ---------------------------------------------------------------- tracking of a ZMP step


def test_zmp_tracks_step_reference(step_run: dict[str, np.ndarray]) -> None:
    t, zmp, ref = step_run["t"], step_run["zmp"], step_run["ref"]
    err = np.abs(zmp - ref)
    # The cart-table ZMP is continuous, so a step cannot be followed instantly; measured max
    # error 0.0382 m (at the step sample), asserted with ~10 % margin.
    assert err.max() < 0.042
    # The step is already inside the 1.6 s preview at t = 0, so the controller must start the
    # CoM moving from rest: a start-up ZMP excursion, measured 5.7e-3 m at t = 10 ms.
    assert err[t < 0.1].max() < 6.5e-3
    # Elsewhere (>= 0.1 s from the start and from the step) within 0.4 mm; measured 3.2e-4 m.
    far = (t >= 0.1) & (np.abs(t - 1.5) >= 0.1)
    assert err[far].max() < 4e-4
    # Steady state (>= 1.5 s after the step): measured 1.3e-8 m.
    assert err[t >= 3.0].max() < 1e-6


def test_com_settles_at_final_zmp(step_run: dict[str, np.ndarray]) -> None:
    assert abs(step_run["com"][-1] - STEP) < 1e-6
    assert abs(step_run["vel"][-1]) < 1e-5
    assert abs(step_run["acc"][-1]) < 1e-4


def test_com_anticipates_zmp_step(step_run: dict[str, np.ndarray]) -> None:
    com, zmp = step_run["com"], step_run["zmp"]
    k_step = int(step_run["k_step"])
    # The reference is still 0 up to k_step - 1, yet the CoM is already on its way: the bounded
    # (stable-inversion) CoM is STEP/2 = 0.05 m at the step; measured 0.0496 m one sample before
    # it and 0.0250 m 0.2 s before it.
    assert com[k_step - 1] > 0.045
    assert com[k_step - round(0.2 / DT)] > 0.02
    assert step_run["vel"][k_step - 1] > 0.1  # m/s; bounded solution: ω·STEP/2 = 0.175 m/s
    # Non-minimum-phase signature: just before the forward step the ZMP first moves backwards.
    assert zmp[k_step - round(0.05 / DT) : k_step].min() < -2.5e-3  # measured -3.2e-3 m


def test_step_matches_simulate() -> None:
    t, ref = _step_reference(1.0, 2.5)
    ctrl = PreviewController(DT, H, 1.0)
    out = ctrl.simulate(ref)
    n = ctrl.n_preview
    padded = np.concatenate((ref, np.full(n, ref[-1])))
    ctrl.reset()
    states = [ctrl.state]
    for k in range(ref.size - 1):
        states.append(ctrl.step(padded[k + 1 : k + 1 + n]))
    states = np.array(states)
    np.testing.assert_allclose(states[:, 0], out["com"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(states[:, 2], out["acc"], rtol=0, atol=1e-10)
    assert ctrl.zmp == pytest.approx(out["zmp"][-1], abs=1e-12)
    assert out["t"][-1] == pytest.approx(t[-1])


def test_standing_still_off_origin_is_an_equilibrium() -> None:
    ctrl = PreviewController(DT, H, 1.6, x0=(0.1, 0.0, 0.0))
    out = ctrl.simulate(np.full(400, 0.1))
    assert np.abs(out["com"] - 0.1).max() < 1e-12
    assert np.abs(out["jerk"]).max() < 1e-9


# ---------------------------------------------------------------- the Riccati solution


def _augmented(dt: float, h: float, g: float) -> tuple[np.ndarray, np.ndarray]:
    a = np.array([[1.0, dt, dt**2 / 2], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    b = np.array([[dt**3 / 6], [dt**2 / 2], [dt]])
    c = np.array([[1.0, 0.0, -h / g]])
    at = np.block([[np.ones((1, 1)), c @ a], [np.zeros((3, 1)), a]])
    bt = np.vstack([c @ b, b])
    return at, bt


@pytest.mark.parametrize(("q_e", "r"), [(1.0, 1e-6), (10.0, 1e-4)])
def test_dare_solution_and_closed_loop(q_e: float, r: float) -> None:
    ctrl = PreviewController(DT, H, 1.6, q_e=q_e, r=r)
    gains = ctrl.gains
    at, bt = _augmented(DT, H, G)
    q = np.diag([q_e, 0.0, 0.0, 0.0])
    p = np.asarray(gains.p)
    s = r + (bt.T @ p @ bt).item()
    residual = at.T @ p @ at - (at.T @ p @ bt) @ (bt.T @ p @ at) / s + q - p
    assert np.abs(residual).max() < 1e-10 * np.abs(p).max()
    np.testing.assert_allclose(p, p.T, rtol=0, atol=1e-9 * np.abs(p).max())
    assert np.linalg.eigvalsh(p).min() > -1e-9 * np.abs(p).max()

    k = (bt.T @ p @ at / s).ravel()
    assert gains.gi == pytest.approx(k[0], rel=1e-10)
    np.testing.assert_allclose(gains.gx, k[1:], rtol=1e-10)
    acl = at - bt @ k[None, :]
    assert max(abs(np.linalg.eigvals(acl))) < 1.0

    # Kajita's recursion for the preview gains: Gp(1) = -Gi, X1 = -Acᵀ P Ĩ, Gp(j) = Bᵀ X_{j-1}/s.
    i_t = np.array([[1.0], [0.0], [0.0], [0.0]])
    gp = [-k[0]]
    x = -acl.T @ p @ i_t
    for _ in range(1, gains.n_preview):
        gp.append((bt.T @ x).item() / s)
        x = acl.T @ x
    assert gains.gp.shape == (round(1.6 / DT),)
    np.testing.assert_allclose(gains.gp, gp, rtol=1e-8, atol=1e-8 * abs(gp[0]))


# ---------------------------------------------------------------- vs. the bounded LIP CoM


def _bounded_com(t: np.ndarray, ref: np.ndarray, sub: int = 50) -> np.ndarray:
    """Bounded CoM of the LIP for the sampled ``ref`` (linearly interpolated, constant after).

    x_u(t) = ω ∫₀^∞ e^{−ωτ} zmp(t+τ) dτ and x_s(t) = e^{−ωt} x_s(0) + ω ∫₀^t e^{−ω(t−s)} zmp(s) ds
    by the trapezoid rule on a grid ``sub`` times finer than the samples; x_s(0) = −x_u(0) so
    that c(0) = (x_u(0) + x_s(0)) / 2 = 0.
    """
    t_end = t[-1]
    s = np.linspace(t[0], t_end, (t.size - 1) * sub + 1)
    hs = s[1] - s[0]
    z = np.interp(s, t, ref)
    f = np.exp(-OMEGA * (s - t_end)) * z
    tail = np.concatenate((np.cumsum((0.5 * hs * (f[1:] + f[:-1]))[::-1])[::-1], [0.0]))
    x_u = OMEGA * np.exp(OMEGA * (s - t_end)) * tail + np.exp(-OMEGA * (t_end - s)) * ref[-1]
    gz = np.exp(OMEGA * (s - t_end)) * z
    head = np.concatenate(([0.0], np.cumsum(0.5 * hs * (gz[1:] + gz[:-1]))))
    x_s = -x_u[0] * np.exp(-OMEGA * (s - s[0])) + OMEGA * np.exp(-OMEGA * (s - t_end)) * head

    # Spot-check the fine-grid quadrature of x_u against scipy.integrate.quad.
    def zmp_c(x: float) -> float:
        return float(np.interp(x, t, ref))

    for tk in (0.0, 2.5, float(t[round(2.995 / DT)]), 3.2):
        kinks = [x - tk for x in (2.995, 3.0) if x > tk]  # ends of the interpolated step
        val, _ = quad(
            lambda tau, tk=tk: math.exp(-OMEGA * tau) * zmp_c(tk + tau),
            0.0,
            t_end - tk,
            points=kinks or None,
            limit=200,
            epsabs=1e-13,
        )
        val = OMEGA * val + math.exp(-OMEGA * (t_end - tk)) * ref[-1]
        assert abs(val - x_u[round((tk - s[0]) / hs)]) < 1e-8  # trapezoid error ~1e-9 m
    return 0.5 * (x_u + x_s)[::sub]


def test_longer_preview_approaches_bounded_com() -> None:
    t, ref = _step_reference(3.0, 7.0)  # long rest: x_u(0) = 0.1 e^{-3ω} ≈ 3e-6 m
    c_bounded = _bounded_com(t, ref)
    assert abs(c_bounded[0]) < 1e-15
    assert c_bounded[-1] == pytest.approx(STEP, abs=1e-6)
    gaps = []
    for preview in (1.0, 1.6, 2.5):
        com = PreviewController(DT, H, preview).simulate(ref)["com"]
        gaps.append(float(np.abs(com - c_bounded).max()))
    print(f"\nmax |c_preview - c_bounded| for preview 1.0/1.6/2.5 s: {gaps}")
    assert gaps[0] > gaps[1] > gaps[2]
    # measured 1.90e-3, 2.33e-4, 1.14e-5 m: roughly the e^{-ω T} truncation of x_u.
    assert gaps[0] < 2.5e-3
    assert gaps[1] < 3e-4
    assert gaps[2] < 2e-5


def test_small_r_long_preview_limit_is_the_bounded_com() -> None:
    # Sec. IV-D of the seed paper: R -> 0 and infinite preview give the bounded CoM with
    # x_s(0) = 0 (here x_s(0) = -x_u(0) ≈ -3e-6 m); measured gap 9.5e-7 m (discretisation).
    t, ref = _step_reference(3.0, 7.0)
    com = PreviewController(DT, H, 4.0, r=1e-8).simulate(ref)["com"]
    assert np.abs(com - _bounded_com(t, ref)).max() < 2e-6


# ---------------------------------------------------------------- input validation


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"dt": 0.0}, "dt"),
        ({"dt": -0.005}, "dt"),
        ({"dt": math.nan}, "dt"),
        ({"dt": math.inf}, "dt"),
        ({"height": 0.0}, "height"),
        ({"height": -0.8}, "height"),
        ({"height": math.nan}, "height"),
        ({"preview_time": 0.001}, "preview_time"),
        ({"preview_time": 0.0}, "preview_time"),
        ({"preview_time": math.inf}, "preview_time"),
        ({"q_e": 0.0}, "q_e"),
        ({"q_e": -1.0}, "q_e"),
        ({"r": 0.0}, "r"),
        ({"r": math.nan}, "r"),
        ({"g": 0.0}, "g"),
        ({"x0": (0.0, 0.0)}, "x0"),
        ({"x0": (0.0, math.nan, 0.0)}, "x0"),
        ({"zmp_ref0": math.inf}, "zmp_ref0"),
    ],
)
def test_bad_parameters_raise(kwargs: dict[str, object], name: str) -> None:
    args: dict[str, object] = {"dt": DT, "height": H, "preview_time": 1.6}
    args.update(kwargs)
    with pytest.raises(ValueError, match=rf"\b{name}\b"):
        PreviewController(**args)  # type: ignore[arg-type]


def test_preview_time_equal_to_dt_is_allowed() -> None:
    assert PreviewController(DT, H, DT).n_preview == 1


def test_step_rejects_wrong_preview() -> None:
    ctrl = PreviewController(DT, H, 1.0)
    n = ctrl.n_preview
    before = ctrl.state
    for bad in (np.zeros(n - 1), np.zeros(n + 1), np.zeros((n, 1)), np.zeros(0)):
        with pytest.raises(ValueError, match="zmp_preview"):
            ctrl.step(bad)
    bad = np.zeros(n)
    bad[-1] = math.nan
    with pytest.raises(ValueError, match="zmp_preview"):
        ctrl.step(bad)
    np.testing.assert_array_equal(ctrl.state, before)
    ctrl.step(np.zeros(n))  # the right length works


def test_simulate_rejects_bad_reference() -> None:
    ctrl = PreviewController(DT, H, 1.0)
    for bad in (np.zeros(0), np.zeros((3, 2)), np.array([0.0, math.inf])):
        with pytest.raises(ValueError, match="zmp_ref"):
            ctrl.simulate(bad)
