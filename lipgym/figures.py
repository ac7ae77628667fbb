"""Figures of the seed paper (Fig. 4, 5, 6/7, 9) and a preview-control comparison, from lipgym.lip.

Run ``python -m lipgym.figures --out DIR [--dpi 120]``; it writes into ``DIR``:

- ``fig4_bounded_family.png``: ZMP step at 0.5 s, the unique bounded ``x_u*(t)`` (eq. 15) vs a
  family of convergent components ``x_s(t)`` (eq. 13) and the CoM of each (eq. 11).
- ``fig5_final_value.png``: bounded vs final-value CoM for the ramp ZMP ``z = t`` (Sec. IV-A).
- ``fig6_compensation.png``: swing-foot compensation (eq. 19) and the swing-foot path (Fig. 7).
- ``fig9_design.png``: the 3-step rest-to-rest design example (Sec. V-C).
- ``preview_vs_bounded.png``: Kajita preview control vs the closed-form bounded CoM (Sec. IV-D).

All quantities are sagittal (x forward, z up), in SI units: s, m, m/s. The numbers shown in the
figures are printed to stdout. Plots use matplotlib's non-interactive Agg backend.
"""

from __future__ import annotations

import argparse
import math
import textwrap
from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from lipgym import lip
from lipgym.lip import BoundedCoM, FinalValueCoM, PiecewisePolynomial, omega_from_height

__all__ = ["FIGURES", "main", "walking_zmp"]

BOX = {"fc": "white", "ec": "0.7", "alpha": 0.9}
ZMP_STYLE = {"color": "k", "lw": 1.6, "label": "ZMP reference $x_{zmp}^d$"}
STYLE = {"font.size": 9, "axes.titlesize": 9.5, "legend.fontsize": 8, "axes.grid": True}
STYLE |= {"grid.alpha": 0.3, "axes.spines.top": False, "axes.spines.right": False}


def _figure(size: tuple[float, float], title: str, caption: str, bottom: float) -> Figure:
    """A constrained-layout figure with a bold title and a wrapped caption below the axes."""
    fig = plt.figure(figsize=size, layout="constrained")
    fig.get_layout_engine().set(rect=(0.0, bottom, 1.0, 1.0 - bottom))
    fig.suptitle(title, fontweight="bold")
    width = int(size[0] * 15)
    fig.text(0.01, 0.01, textwrap.fill(caption, width), fontsize=7.5, va="bottom", ha="left")
    return fig


def _note(
    ax: Axes, text: str, xy: tuple[float, float], xytext: tuple[float, float], color: str
) -> None:
    """An annotation with an arrow from ``xytext`` to ``xy`` (data coordinates)."""
    arrow = {"arrowstyle": "->", "color": color, "lw": 0.8}
    ax.annotate(text, xy=xy, xytext=xytext, color=color, fontsize=8, arrowprops=arrow)


def fig4_bounded_family(xs0_values: Sequence[float] = (-0.5, -0.25, 0.0, 0.25, 0.5)) -> Figure:
    """Fig. 4: ZMP step 0 → 1 m at t = 0.5 s, h = 0.8 m; unique x_u*(t), a family of x_s(t)."""
    omega = omega_from_height(0.8)
    zmp = PiecewisePolynomial.step(0.5)
    t = np.linspace(0.0, 2.5, 801)
    ref = BoundedCoM(zmp, omega, xs0=0.0)
    xu0 = ref.xu0
    print(
        f"[fig4] omega = {omega:.4f} 1/s, x_u*(0) = {xu0:.6f} m, e^(-0.5 omega) = "
        f"{math.exp(-0.5 * omega):.6f} m"
    )
    cap = (
        f"The step ZMP is known in advance, so the bounded divergent component x_u*(t) (eq. 15) "
        f"rises before the step: x_u*(0) = e^(−0.5ω) = {xu0:.4f} m (ω = {omega:.3f} 1/s). Every "
        f"x_s(0) gives a valid bounded CoM x_c = (x_u* + x_s)/2; the thick one, "
        f"x_s(0) = −x_u*(0), starts the CoM at x_c(0) = 0 (eq. 18)."
    )
    fig = _figure(
        (8.0, 3.9),
        "Fig. 4 — bounded trajectories for a ZMP step at t = 0.5 s (h = 0.8 m)",
        cap,
        0.12,
    )
    ax_c, ax_x = fig.subplots(1, 2, sharey=True)
    cmap = plt.get_cmap("viridis")
    values = sorted([*xs0_values, -xu0])
    for i, xs0 in enumerate(values):
        plan = BoundedCoM(zmp, omega, xs0=xs0)
        special = math.isclose(xs0, -xu0)
        col = "C3" if special else cmap(i / (len(values) - 1) * 0.85)
        kw = {"color": col, "lw": 2.2 if special else 1.1}
        lab = f"$x_s(0)={xs0:+.3f}$" + (" (eq. 18, $x_c(0)=0$)" if special else "")
        ax_c.plot(t, plan.convergent(t), ls="--", label=lab, **kw)
        ax_x.plot(t, plan.position(t), label=lab, **kw)
    for ax in (ax_c, ax_x):
        ax.plot(t, zmp(t), **ZMP_STYLE)
        ax.plot(t, ref.divergent(t), color="C1", lw=2.4, label="$x_u^*(t)$ (unique)")
        ax.set_xlabel("time $t$ (s)")
        ax.set_xlim(t[0], t[-1])
    _note(ax_c, f"$x_u^*(0)=e^{{-0.5\\omega}}={xu0:.3f}$ m", (0.0, xu0), (0.9, 0.25), "C1")
    ax_c.plot([0.0], [xu0], "o", color="C1")
    ax_c.set_ylabel("position (m)")
    ax_c.set_title("(a) $x_u^*$ (solid), $x_s$ (dashed; colours as in b)")
    ax_x.set_title("(b) CoM $x_c=(x_u^*+x_s)/2$")
    ax_x.legend(loc="lower right")
    return fig


def fig5_final_value() -> Figure:
    """Fig. 5: ramp ZMP z = t, h = 0.8 m, T = 2 s, x_c(0) = 0: bounded vs final-value CoM."""
    omega, T = omega_from_height(0.8), 2.0
    zmp = PiecewisePolynomial.ramp(1.0)
    bounded = BoundedCoM(zmp, omega, com0=0.0)
    fv2 = FinalValueCoM(zmp, omega, com0=0.0, comT=2.0, T=T)
    fvd = FinalValueCoM(zmp, omega, com0=0.0, comT=1.98, T=T)
    t = np.linspace(0.0, 4.0, 801)
    xb_T, xd_4, xb_4 = fv2.bounded_final_value, float(fvd.position(4.0)), float(bounded.position(4))
    gap2 = float(np.max(np.abs(fv2.position(t) - bounded.position(t))))
    print(
        f"[fig5] x_c^B(T=2) = {xb_T:.6f} m (paper: 2.018); x_c^A(T)=2: a = "
        f"{fv2.divergence_coefficient:.3e} m, max |x_c^A - x_c^B| on [0,4] s = {gap2:.3e} m"
    )
    print(
        f"[fig5] x_c^A(T)=1.98: a = {fvd.divergence_coefficient:.4e} m, x_c^A(4) = {xd_4:.4f} m "
        f"vs x_c^B(4) = {xb_4:.4f} m; xdot_c^A(0) = {float(fvd.velocity(0.0)):.6f} m/s"
    )
    cap = (
        f"For z = t and x_c(0) = 0 the bounded CoM is exactly x_c^B(t) = t, so x_c^B(T) = "
        f"{xb_T:.6f} m: the final-value solution with x_c^A(T) = 2 coincides with it "
        f"(a = {fv2.divergence_coefficient:.1e} m, max gap {gap2:.1e} m). The paper's "
        f"'x_c^B(T) = 2.018 ≠ 2' cannot hold for these parameters. With x_c^A(T) = 1.98 "
        f"(a = {fvd.divergence_coefficient:.3e} m in x_c^A = x_c^B + a sinh ωt) the solution "
        f"meets its end condition but diverges after T: x_c^A(4 s) = {xd_4:.2f} m vs "
        f"x_c^B(4 s) = {xb_4:.2f} m."
    )
    fig = _figure(
        (8.0, 4.0),
        "Fig. 5 — bounded vs final-value CoM for a ramp ZMP (h = 0.8 m, T = 2 s)",
        cap,
        0.15,
    )
    ax, ax_g = fig.subplots(1, 2)
    ax.plot(t, zmp(t), color="k", lw=1.0, label="ZMP $x_{zmp}^d=t$ (= $x_c^B$ here)")
    ax.plot(t, bounded.position(t), color="C0", lw=3.0, alpha=0.6, label="bounded $x_c^B$")
    ax.plot(t, fv2.position(t), color="C2", ls="--", label="final value, $x_c^A(T)=2$")
    ax.plot(t, fvd.position(t), color="C3", label="final value, $x_c^A(T)=1.98$")
    ax.set_ylim(-0.5, 4.5)
    _note(ax, f"$x_c^A(4\\,s)={xd_4:.1f}$ m", (3.56, -0.5), (2.1, 0.3), "C3")
    ax.set_title("(a) CoM $x_c$ (y-axis clipped)")
    ax.set_ylabel("position (m)")
    ax.legend(loc="upper left")
    gap = np.abs(fvd.position(t) - bounded.position(t))
    ax_g.semilogy(t[1:], gap[1:], color="C3", label=r"$|x_c^A-x_c^B|$, $x_c^A(T)=1.98$")
    envelope = abs(fvd.divergence_coefficient) * np.exp(omega * t[1:]) / 2
    ax_g.semilogy(t[1:], envelope, "k:", label=r"$|a|\,e^{\omega t}/2$")
    ax_g.plot([T], [0.02], "o", color="C3")
    ax_g.annotate("0.02 m at T", xy=(T, 0.02), xytext=(2.2, 0.004), fontsize=8)
    ax_g.set_title("(b) distance from the bounded solution")
    ax_g.set_ylabel("gap (m)")
    ax_g.legend(loc="lower right")
    for a in (ax, ax_g):
        a.axvline(T, color="0.4", ls="-.", lw=1)
        a.text(T, 1.0, " T", transform=a.get_xaxis_transform(), va="top", color="0.3")
        a.set_xlabel("time $t$ (s)")
        a.set_xlim(0, 4)
    return fig


def fig6_compensation() -> Figure:
    """Fig. 6/7: swing-foot compensation for a G1-like robot, one 0.3 m step, h = 0.62 m."""
    M, m_f, h, step, z_max = 33.0, 3.5, 0.62, 0.3, 0.05
    omega = omega_from_height(h)
    t_lift, t_land, t_ds = 0.5, 1.1, 0.2
    zd = PiecewisePolynomial.from_levels([0.0, step], [t_land], t_ds)
    foot_x = PiecewisePolynomial.transfer(t_lift, t_land, 0.0, step, t0=0.0)
    dur = t_land - t_lift  # z_f(u) = 16 z_max u²(1−u)²: zero height and velocity at both ends
    bump = 16 * z_max * np.array([0.0, 0.0, 1.0, -2.0, 1.0]) / dur ** np.arange(5)
    foot_z = PiecewisePolynomial([0.0, t_lift, t_land], [[0.0], bump, [0.0]])
    comp = lip.swing_foot_compensation(zd, foot_x, foot_z, m_f, M)
    naive = BoundedCoM(zd, omega, com0=0.0)
    comped = lip.compensated_plan(zd, comp, omega, com0=0.0)
    t = np.linspace(0.0, 2.5, 1001)
    zmp_naive = lip.multibody_zmp(naive, foot_x, foot_z, m_f, M, omega)(t)
    zmp_comp = lip.multibody_zmp(comped, foot_x, foot_z, m_f, M, omega)(t)
    err_n, err_c = np.max(np.abs(zmp_naive - zd(t))), np.max(np.abs(zmp_comp - zd(t)))
    dcom = np.max(np.abs(comped.position(t) - naive.position(t)))
    print(
        f"[fig6] max |multibody ZMP - desired|: uncompensated {err_n:.4f} m, compensated "
        f"{err_c:.2e} m; max CoM shift by the compensation {dcom:.4f} m"
    )
    cap = (
        f"3-mass model, body {M - m_f:.1f} kg at h = {h} m plus a {m_f} kg swing leg, vertical "
        f"foot acceleration neglected; one {step} m step (swing {t_lift}–{t_land} s, double "
        f"support {t_land}–{t_land + t_ds:.1f} s). The uncompensated bounded CoM of x_zmp^d "
        f"puts the multibody ZMP up to {err_n * 1e3:.1f} mm off the reference; the bounded CoM "
        f"of x_zmp^d + x_zmp^comp (eq. 19) tracks it to {err_c:.0e} m."
    )
    fig = _figure(
        (8.0, 5.6), "Fig. 6/7 — swing-foot compensation (G1-like: M = 33 kg, h = 0.62 m)", cap, 0.09
    )
    gs = fig.add_gridspec(2, 2, height_ratios=(1.5, 1.0))
    ax_z = fig.add_subplot(gs[0, 0])
    ax_c = fig.add_subplot(gs[0, 1], sharex=ax_z)
    ax_f = fig.add_subplot(gs[1, :])
    ax_z.plot(t, zd(t), **ZMP_STYLE)
    ax_z.plot(t, zmp_naive, color="C3", label="multibody ZMP, uncompensated")
    ax_z.plot(t, zmp_comp, color="C0", ls="--", label="multibody ZMP, compensated")
    ax_z.plot(t, comp(t), color="C2", lw=1, label="compensation $x_{zmp}^{comp}$")
    ax_z.set_ylabel("ZMP x (m)")
    ax_z.set_xlabel("time $t$ (s)")
    ax_z.set_title("(a) ZMP: desired vs 3-mass model (shaded: swing)")
    ax_z.legend(loc="center right")
    ax_c.plot(t, zd(t), color="k", lw=1, alpha=0.5, label="ZMP reference")
    ax_c.plot(t, naive.position(t), color="C3", label="CoM, uncompensated")
    ax_c.plot(t, comped.position(t), color="C0", ls="--", label="CoM, compensated")
    ax_c.plot(t, foot_x(t), color="C4", lw=1, ls=":", label="swing foot $x_f$")
    ax_c.set_ylabel("body CoM x (m)")
    ax_c.set_xlabel("time $t$ (s)")
    ax_c.set_title("(b) body CoM")
    ax_c.legend(loc="lower right")
    ax_c.set_xlim(t[0], t[-1])
    for a in (ax_z, ax_c):
        a.axvspan(t_lift, t_land, color="C4", alpha=0.08, lw=0)
    ts = np.linspace(t_lift, t_land, 25)
    ax_f.plot(foot_x(ts), foot_z(ts) * 100, color="C4", lw=1.2)
    ax_f.plot(foot_x(ts), foot_z(ts) * 100, "o", color="C4", ms=3.5)
    ax_f.text(0.035, 0.3, f"lift-off\nt = {t_lift} s", fontsize=8)
    ax_f.text(step - 0.035, 0.3, f"touch-down\nt = {t_land} s", fontsize=8, ha="right")
    ax_f.text(step / 2, z_max * 108, f"max height {z_max * 100:.0f} cm", ha="center", fontsize=8)
    ax_f.set_xlabel("swing foot x (m)")
    ax_f.set_ylabel("swing foot height z (cm)")
    ax_f.set_ylim(0, z_max * 100 * 1.25)
    ax_f.set_xlim(-0.03, step + 0.03)
    ax_f.set_title("(c) = Fig. 7: swing foot x–z path\n(markers every 25 ms)")
    return fig


def fig9_design(
    starts: Sequence[float] = (0.6, 1.4, 2.2), t_ds: float = 0.2, L: float = 0.3
) -> Figure:
    """Fig. 9: 3 basis steps, boundedness from rest, zero final velocity, distance L (m)."""
    omega = omega_from_height(0.8)
    t_f = starts[-1] + t_ds
    prob = lip.DesignProblem(lip.gait_basis(starts, t_ds), omega, com0=0.0)
    sol = prob.boundedness(vel0=0.0).com_velocity(t_f, 0.0).total_distance(L).solve()
    closed = lip.three_step_rest_to_rest_alpha(starts, omega, L)
    diff = float(np.max(np.abs(sol.alpha - closed)))
    a_str = ", ".join(f"{a:+.4f}" for a in sol.alpha)
    print(
        f"[fig9] alpha = [{a_str}] m ({sol.method}, residual {sol.max_residual:.1e}); "
        f"closed form {np.array2string(closed, precision=4)}; max diff {diff:.1e} m"
    )
    t = np.linspace(0.0, 3.5, 1401)
    plan = sol.plan
    cap = (
        f"Constraints: start at rest at 0 (boundedness, eq. 23), ẋ_c({t_f:.1f} s) = 0, "
        f"Σα = L = {L} m (eq. 24); quintic double-support transfers of {t_ds} s. The ZMP steps "
        f"backward, forward, backward so the LIP first falls forward and is then stopped at L. "
        f"α from DesignProblem equal three_step_rest_to_rest_alpha to {diff:.0e} m."
    )
    fig = _figure(
        (8.0, 4.9),
        f"Fig. 9 — simultaneous ZMP/CoM design: 3 steps, rest to rest (h = 0.8 m, L = {L} m)",
        cap,
        0.1,
    )
    ax, ax_v = fig.subplots(2, 1, sharex=True, height_ratios=(1.6, 1.0))
    ax.plot(t, sol.zmp(t), **ZMP_STYLE)
    ax.plot(t, plan.position(t), color="C0", lw=1.8, label="bounded CoM $x_c$")
    ax.axhline(L, color="0.5", ls=":", lw=1)
    ax.text(3.45, L + 0.01, f"L = {L} m", ha="right", va="bottom", color="0.3", fontsize=8)
    level = 0.0
    for i, (s, a) in enumerate(zip(starts, sol.alpha, strict=True)):
        for axx in (ax, ax_v):
            axx.axvspan(s, s + t_ds, color="C1", alpha=0.12, lw=0)
        level += a
        text_xy = (s + t_ds + 0.05, level + (0.05 if a > 0 else -0.07))
        _note(ax, f"$\\alpha_{i + 1}={a:+.3f}$ m", (s + t_ds, level), text_xy, "C1")
    box = f"closed form (three_step_rest_to_rest_alpha):\n{', '.join(f'{a:+.3f}' for a in closed)}"
    box += f" m  (|Δ| ≤ {diff:.0e})"
    ax.text(0.02, 0.95, box, transform=ax.transAxes, va="top", fontsize=8, bbox=BOX)
    ax.set_ylabel("x (m)")
    ax.set_ylim(-0.12, 0.5)
    ax.legend(loc="lower right")
    ax.set_title("(a) designed ZMP and CoM (shaded: double support)")
    ax_v.plot(t, plan.velocity(t), color="C0")
    ax_v.plot([0.0, t_f], [0.0, 0.0], "o", color="C3", label="$\\dot x_c=0$ imposed")
    ax_v.set_ylabel("CoM velocity (m/s)")
    ax_v.set_xlabel("time $t$ (s)")
    ax_v.set_xlim(t[0], t[-1])
    ax_v.legend(loc="upper right")
    ax_v.set_title("(b) CoM velocity")
    return fig


def walking_zmp(
    n_steps: int = 6, step: float = 0.2, rest: float = 3.0, period: float = 0.8, t_ds: float = 0.15
) -> PiecewisePolynomial:
    """A walking-like sagittal ZMP (m): rest at 0 for ``rest`` s, then ``n_steps`` of ``step``."""
    levels = step * np.arange(n_steps + 1)
    return PiecewisePolynomial.from_levels(levels, rest + period * np.arange(n_steps), t_ds)


def preview_vs_bounded(
    previews: Sequence[float] = (1.0, 1.6, 2.5), dt: float = 0.005, h: float = 0.8
) -> Figure:
    """Preview-control CoM (Kajita 2003, R = 1e-6) vs the closed-form bounded CoM, 6 steps."""
    omega = omega_from_height(h)
    zmp = walking_zmp()
    t = dt * np.arange(round(11.0 / dt) + 1)
    ref = zmp(t)
    bounded = BoundedCoM(zmp, omega, com0=0.0).position(t)
    coms, gaps = {}, {}
    for p in previews:
        coms[p] = lip.PreviewController(dt, h, p).simulate(ref)["com"]
        gaps[p] = np.abs(coms[p] - bounded)
    print(
        "[preview] max |c_preview - c_bounded| (m): "
        + ", ".join(f"T_p = {p} s: {gaps[p].max():.3e}" for p in previews)
    )
    cap = (
        f"6 steps of 0.2 m after a 3 s rest, quintic 0.15 s transfers, h = {h} m, dt = "
        f"{dt * 1e3:.0f} ms, Q_e = 1, R = 1e-6. The preview controller only sees T_p ahead; the "
        "gap to the bounded CoM (com0 = 0, infinite preview) shrinks roughly like e^(−ωT_p): "
        "before 3 s − T_p it does not yet see the first step that the bounded CoM anticipates. "
        "Max gaps: " + ", ".join(f"{gaps[p].max():.1e} m for {p} s" for p in previews) + "."
    )
    fig = _figure(
        (8.0, 5.8), "Preview control vs closed-form bounded CoM (walking-like ZMP)", cap, 0.11
    )
    ax, ax_g = fig.subplots(2, 1, sharex=True)
    ax.plot(t, ref, **ZMP_STYLE)
    ax.plot(t, bounded, color="C0", lw=3.0, alpha=0.5, label="bounded CoM (closed form)")
    for i, p in enumerate(previews):
        ax.plot(t, coms[p], color=f"C{i + 1}", lw=1, ls="--", label=f"preview CoM, $T_p={p}$ s")
        lab = f"$T_p={p}$ s (max {gaps[p].max():.1e} m)"
        ax_g.semilogy(t, np.maximum(gaps[p], 1e-10), color=f"C{i + 1}", lw=1, label=lab)
    zoom = ax.inset_axes((0.64, 0.2, 0.34, 0.42))
    win = (t >= 3.9) & (t <= 4.1)
    zoom.plot(t[win], bounded[win], color="C0", lw=3.0, alpha=0.5)
    for i, p in enumerate(previews):
        zoom.plot(t[win], coms[p][win], color=f"C{i + 1}", lw=1, ls="--")
    lo, hi = bounded[win].min(), bounded[win].max()
    zoom.set_ylim(lo - 0.1 * (hi - lo), hi + 0.1 * (hi - lo))
    zoom.set_xlim(3.9, 4.1)
    zoom.set_xticks([3.9, 4.0, 4.1])
    zoom.tick_params(labelsize=7)
    zoom.set_title("zoom 3.9–4.1 s", fontsize=7.5)
    ax.indicate_inset_zoom(zoom, edgecolor="0.4")
    ax.set_ylabel("x (m)")
    ax.set_title("(a) ZMP reference and CoM")
    ax.legend(loc="upper left")
    ax_g.set_ylabel(r"$|x_c^{preview}-x_c^{bounded}|$ (m)")
    ax_g.set_xlabel("time $t$ (s)")
    ax_g.set_ylim(1e-8, 1e-1)
    ax_g.set_xlim(t[0], t[-1])
    ax_g.legend(loc="upper right", ncol=3)
    ax_g.set_title("(b) CoM gap to the bounded solution (log scale)")
    return fig


FIGURES = {
    "fig4_bounded_family.png": fig4_bounded_family,
    "fig5_final_value.png": fig5_final_value,
    "fig6_compensation.png": fig6_compensation,
    "fig9_design.png": fig9_design,
    "preview_vs_bounded.png": preview_vs_bounded,
}
"""File name → function building the figure."""


def main(argv: Sequence[str] | None = None) -> list[Path]:
    """Write every figure of :data:`FIGURES` into ``--out``; return the written paths."""
    parser = argparse.ArgumentParser(
        "python -m lipgym.figures",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder (created)")
    parser.add_argument("--dpi", type=int, default=120, help="resolution (default 120)")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    written = []
    with plt.rc_context(STYLE):
        for name, build in FIGURES.items():
            fig = build()
            path = args.out / name
            fig.savefig(path, dpi=args.dpi)
            plt.close(fig)
            written.append(path)
            print(f"wrote {path}")
    return written


if __name__ == "__main__":
    main()
