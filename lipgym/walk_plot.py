"""The figures of one walk: tracking, the DCM, touchdowns and footsteps (:func:`plot_walk`), and
the velocity against the command (:func:`plot_velocity`, e.g. over a random joystick).

What a push recovery looks like at a glance: the measured and the planned DCM (the plan is
re-anchored on the measured state whenever the recovery changes the footsteps, so the two meet
there), the push window, the measured touchdowns, and in the ground plane the footprints with
every landing target the plan held over the walk (the recovery's choices, tick by tick).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from lipgym.walk_scenario import WalkResult

__all__ = ["plot_velocity", "plot_walk", "stride_velocity"]

_FOOT_COLOURS = ("tab:green", "tab:purple")  # left, right


def _touchdowns(t: np.ndarray, contact: np.ndarray) -> list[tuple[float, int]]:
    """(time, side) of each measured touchdown: a foot loaded again after being unloaded."""
    out = []
    for side in (0, 1):
        c = contact[:, side].astype(bool)
        for i in np.flatnonzero(c[1:] & ~c[:-1]) + 1:
            out.append((float(t[i]), side))
    return sorted(out)


def plot_walk(result: WalkResult, path: str) -> None:
    """Write the walk's figure (PNG) to ``path``; ``result`` must be recorded
    (``WalkScenario(record=True)``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Rectangle

    s = result.series
    if not s:
        raise ValueError("plot_walk needs a result recorded with WalkScenario(record=True)")
    t = s["t"]
    push = s.get("push", np.array([]))
    downs = _touchdowns(t, s["contact"]) if "contact" in s and len(t) else []
    decisions = s.get("recovery", np.zeros((0, 8)))
    fig = plt.figure(figsize=(12, 11), constrained_layout=True)
    gs = fig.add_gridspec(4, 2, height_ratios=(1, 1, 1, 1.4))

    def mark(ax) -> None:
        if push.size:
            ax.axvspan(push[0], push[1], color="tab:red", alpha=0.25, lw=0)
        for td, side in downs:
            ax.axvline(td, color=_FOOT_COLOURS[side], lw=0.6, alpha=0.6)
        ax.grid(alpha=0.3)
        ax.set_xlabel("time (s)")

    for row, (axis, name) in enumerate(((0, "x"), (1, "y"))):
        ax = fig.add_subplot(gs[row, 0])
        ax.plot(t, s["zmp_ref"][:, axis], "k-", lw=1.2, label="ZMP reference")
        ax.plot(t, s["zmp_des"][:, axis], color="tab:orange", lw=0.8, label="ZMP desired")
        ax.plot(t, s["zmp"][:, axis], color="tab:red", lw=0.6, alpha=0.8, label="ZMP measured")
        ax.set_ylabel(f"ZMP {name} (m)")
        mark(ax)
        ax2 = fig.add_subplot(gs[row, 1])
        ax2.plot(t, s["com_ref"][:, axis], "k-", lw=1.2, label="CoM plan (bounded)")
        ax2.plot(t, s["com"][:, axis], color="tab:blue", lw=0.9, label="CoM measured")
        ax2.set_ylabel(f"CoM {name} (m)")
        mark(ax2)
        if row == 0:
            ax.legend(loc="upper left", fontsize=8)
            ax2.legend(loc="upper left", fontsize=8)
    if "dcm" in s:
        for col, (axis, name) in enumerate(((0, "x"), (1, "y"))):
            ax = fig.add_subplot(gs[2, col])
            ax.plot(t, s["dcm_ref"][:, axis], "k-", lw=1.2, label="DCM planned")
            ax.plot(t, s["dcm"][:, axis], color="tab:blue", lw=0.9, label="DCM measured")
            if len(decisions):
                ax.plot(
                    decisions[:, 0],
                    np.interp(decisions[:, 0], t, s["dcm"][:, axis]),
                    "|",
                    color="tab:orange",
                    ms=8,
                    label="recovery re-plan",
                )
                stops = decisions[decisions[:, 7] > 0.5, 0]
                if len(stops):
                    ax.plot(
                        stops[:1],
                        np.interp(stops[:1], t, s["dcm"][:, axis]),
                        "kX",
                        ms=9,
                        label="recovery stop (stand)",
                    )
            ax.set_ylabel(f"DCM {name} (m)")
            mark(ax)
            if col == 0:
                ax.legend(loc="upper left", fontsize=8)
    ax = fig.add_subplot(gs[3, :])
    feet = s["feet"]
    for side, colour in enumerate(_FOOT_COLOURS):
        on = feet[:, side, 2] <= 1e-6
        for x, y in np.unique(np.round(feet[on, side, :2], 3), axis=0):  # sole outlines
            ax.add_patch(
                Rectangle((x - 0.085, y - 0.03), 0.17, 0.06, fill=False, ec=colour, lw=0.8)
            )
    if "next" in s and len(decisions):
        targets = np.unique(np.round(s["next"].reshape(-1, 2), 3), axis=0)
        ax.plot(targets[:, 0], targets[:, 1], ".", color="tab:orange", ms=2, label="targets held")
    ax.plot(s["com_ref"][:, 0], s["com_ref"][:, 1], "k-", lw=1, label="CoM plan")
    ax.plot(s["com"][:, 0], s["com"][:, 1], color="tab:blue", lw=0.8, label="CoM measured")
    if "dcm" in s:
        ax.plot(s["dcm"][:, 0], s["dcm"][:, 1], color="tab:cyan", lw=0.6, label="DCM measured")
    if push.size:
        i = int(np.searchsorted(t, push[0]))
        c = s["com"][min(i, len(t) - 1)]
        ax.annotate(
            "",
            xy=(c[0] + 0.15 * push[2], c[1] + 0.15 * push[3]),
            xytext=(c[0], c[1]),
            arrowprops={"arrowstyle": "-|>", "color": "tab:red", "lw": 2},
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title("footprints (left green, right purple), the push (red), landing targets held")
    ax.legend(loc="upper left", fontsize=8, ncols=5)
    ax.grid(alpha=0.3)
    fig.suptitle(
        f"walk: {result.distance_m:.2f} m, CoM RMS {100 * result.com_rms_m:.2f} cm, "
        f"{len(decisions)} recovery re-plans"
        + (f", push {result.push_delivered_Ns:.1f} N·s" if push.size else "")
        + (f", fell at {result.fall_time_s:.1f} s" if result.fell else "")
    )
    fig.savefig(path, dpi=100)
    plt.close(fig)


def stride_velocity(result: WalkResult, window: float) -> dict[str, np.ndarray]:
    """The walk's velocity in the pelvis heading frame, averaged over ``window`` s (a stride:
    the sway cancels), from a recorded result: ``t`` (s), ``vx``, ``vy`` (m/s) and ``yaw_rate``
    (rad/s), each centred on its window, beside the command in effect (``cmd``, (n, 3))."""
    s = result.series
    t, vel, heading = s["t"], s["com_vel"], np.unwrap(s["heading"])
    n = max(1, round(window / float(np.median(np.diff(t))))) if len(t) > 1 else 1
    kernel = np.ones(n) / n
    c, sn = np.cos(heading), np.sin(heading)
    vx = np.convolve(c * vel[:, 0] + sn * vel[:, 1], kernel, mode="same")
    vy = np.convolve(-sn * vel[:, 0] + c * vel[:, 1], kernel, mode="same")
    yaw_rate = np.convolve(np.gradient(heading, t), kernel, mode="same")
    return {"t": t, "vx": vx, "vy": vy, "yaw_rate": yaw_rate, "cmd": s["cmd"]}


def plot_velocity(result: WalkResult, path: str, window: float) -> None:
    """Write the commanded and the measured (``window``-averaged, heading frame) forward and
    lateral speed and yaw rate of a recorded walk to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not result.series:
        raise ValueError("plot_velocity needs a result recorded with WalkScenario(record=True)")
    v = stride_velocity(result, window)
    fig, axes = plt.subplots(3, 1, figsize=(11, 7), sharex=True, constrained_layout=True)
    names = (("vx", "forward (m/s)"), ("vy", "lateral (m/s)"), ("yaw_rate", "yaw rate (rad/s)"))
    for i, (ax, (key, label)) in enumerate(zip(axes, names, strict=True)):
        ax.step(v["t"], v["cmd"][:, i], where="post", color="k", lw=1.5, label="command")
        ax.plot(v["t"], v[key], color="tab:blue", lw=1.2, label=f"measured ({window:.2f} s mean)")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    if result.fell:
        for ax in axes:
            ax.axvline(result.fall_time_s, color="tab:red", lw=1.5, label="fall")
    axes[0].legend(loc="upper left", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    title = "velocity tracking"
    if result.fell:
        title += f" (fell at {result.fall_time_s:.1f} s)"
    fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
