"""Walking metrics computed from logged trajectories (numpy only).

:func:`path_length` is the distance walked: the length of the horizontal CoM path, in metres,
after the walking sway is averaged out. The points are planar positions ``(x, y)`` in m in one
fixed frame (the MuJoCo world frame in this project: x forward at the start, y left, z up, so
the path is the CoM's ground projection); the length does not depend on which fixed frame, as
long as every sample is in the same one.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["path_length"]


def path_length(points: NDArray[np.float64], window: int) -> float:
    """Length (m) of a planar path after a moving average over ``window`` samples (one stride:
    it removes the lateral sway of walking, so turning on the spot is not counted as distance).

    Args:
        points: positions ``(x, y)`` in m, shape ``(n, 2)``, all in one fixed (world) frame and
            sampled at a constant rate (e.g. the horizontal CoM once per control tick).
        window: samples averaged, ``>= 1`` (clipped to ``n``); one stride's worth of samples.

    Returns:
        The smoothed path's length in m; the true first and last points are kept as its ends.
        0 for fewer than two points.
    """
    if len(points) < 2:
        return 0.0
    w = max(1, min(int(window), len(points)))
    kernel = np.ones(w) / w
    smooth = np.column_stack([np.convolve(points[:, k], kernel, mode="valid") for k in (0, 1)])
    smooth = np.vstack([points[:1], smooth, points[-1:]])  # keep the true start and end
    return float(np.sum(np.hypot(*np.diff(smooth, axis=0).T)))
