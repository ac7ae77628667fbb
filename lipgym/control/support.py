"""Support polygons of N robots: the closest point to a ZMP in the soles in contact.

A robot's support polygon is the convex hull of its soles in contact, each a rectangle about its
sole centre, rotated by the foot's yaw and shrunk by a margin: one rectangle in single support,
the hull of two in double support. Every function works on a batch of N robots with masked array
math (one robot's support phase never branches the Python code):

* a point inside a sole in contact, or with no sole in contact, is returned unchanged;
* with one sole in contact it is clamped to that sole in the sole's frame;
* with two, a point inside the hull is returned unchanged, any other goes to the closest point on
  the hull's boundary. A point that sees the 8 corners all round (no angular gap near π) is
  inside; for the others the hull's edges decide: the directed corner pairs ``i → j`` (a sole's
  own edges and the 32 bridges between the soles) with every corner left of them or on the
  segment ``[i, j]``, tested on the corners that matter (the other sole's, or the neighbours of
  a bridge's ends). The point is outside when it is right of an edge, and then goes to the
  nearest point over the edges, a tie going to the first edge counter-clockwise from the
  lexicographically smallest corner: the arithmetic and the order of a closest-edge search over
  a monotone-chain hull, so both give the same point to the bit. Corners within 1e-11 m of an
  edge's line count as on it, so a nearly straight run of corners is one edge (where the chain's
  choice depends on rounding, the two points differ by rounding).

Positions are world-frame x, y (m), yaws in rad.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "clip_to_support",
    "clip_to_support_batch",
    "sole_clip",
    "sole_frames",
    "support_clip",
]

#: the (x, y) signs of a sole's 4 corners, counter-clockwise from the front left
_SX = np.array([1.0, -1.0, -1.0, 1.0])
_SY = np.array([1.0, 1.0, -1.0, -1.0])
_FLIP = np.array([-1.0, 1.0])
#: |cross product| (m²) below which three corners count as collinear: far above the rounding of
#: world coordinates up to kilometres, far below any sole geometry (1e-12 m² is 1e-11 m off a
#: 0.1 m edge)
_COLLINEAR = 1e-12


def _edge_table() -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.intp]]:
    """The candidate hull edges of two convex quadrilaterals (corners 0–3 and 4–7, each
    counter-clockwise) as flat indices ``i * 8 + j`` of a corner pair ``i → j``: ``(edges (40,),
    edges (160,) each repeated 4 times, tests (160,))``. A candidate is a hull edge when its 4
    test corners ``k`` (pairs ``i → k``) are left of it (or on it): the other sole's corners for
    a sole's own edge, the end corners' neighbours for a bridge between the soles (a supporting
    line of each)."""
    edges, tests = [], []
    for g, o in ((0, 4), (4, 0)):
        for i in range(4):
            edges.append((g + i, g + (i + 1) % 4))
            tests.append([o, o + 1, o + 2, o + 3])
        for i in range(4):
            for j in range(4):
                edges.append((g + i, o + j))
                tests.append([g + (i - 1) % 4, g + (i + 1) % 4, o + (j - 1) % 4, o + (j + 1) % 4])
    flat = np.array([8 * i + j for i, j in edges])
    test = np.array([[8 * i + k for k in t] for (i, _), t in zip(edges, tests, strict=True)])
    return flat, np.repeat(flat, 4), test.ravel()


_EDGES, _EDGES4, _TESTS = _edge_table()
_STARTS = _EDGES // 8


def sole_frames(yaws: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The feet's rotations from their yaws (N, 2) (rad): ``(cs, nc)``, each (N, 2, 2), the
    rows ``(cos, sin)`` and ``(−sin, cos)`` of each foot (its x and y axes in the world)."""
    cs = np.empty((*yaws.shape, 2))
    np.cos(yaws, out=cs[..., 0])
    np.sin(yaws, out=cs[..., 1])
    return cs, cs[..., ::-1] * _FLIP


def sole_clip(
    point: NDArray[np.float64],
    centres: NDArray[np.float64],
    cs: NDArray[np.float64],
    nc: NDArray[np.float64],
    half: NDArray[np.float64],
) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
    """Each point clamped to its own sole, in the sole's frame.

    Args:
        point: points (m), broadcastable to (N, 2, 2) (per robot, per foot, x and y).
        centres: (N, 2, 2) sole centres (m). cs, nc: :func:`sole_frames`.
        half: (2,) half length and width of the (shrunk) sole (m).

    Returns:
        ``(inside (N, 2), clamped (N, 2, 2))``: whether the point lies in the sole, and the
        clamped point (world, m); a point inside comes back through the frame change, so callers
        keep the original point where ``inside``.
    """
    d = point - centres
    local = d[..., :1] * nc[..., ::-1] + d[..., 1:] * cs[..., ::-1]  # (c·dx + s·dy, −s·dx + c·dy)
    inside = (np.abs(local) <= half).all(-1)
    local = np.minimum(np.maximum(local, -half), half)
    return inside, centres + local[..., :1] * cs + local[..., 1:] * nc


def support_clip(
    point: NDArray[np.float64],
    centres: NDArray[np.float64],
    cs: NDArray[np.float64],
    nc: NDArray[np.float64],
    contact: NDArray[np.bool_],
    half: NDArray[np.float64],
) -> NDArray[np.float64]:
    """:func:`clip_to_support_batch` with the feet's :func:`sole_frames` and the shrunk (2,)
    sole half sizes ``half`` (m): ``point`` (N, 2), ``centres`` (N, 2, 2), ``contact`` (N, 2).

    Returns:
        (N, 2) closest points (m), a new array.
    """
    inside, clamped = sole_clip(point[:, None], centres, cs, nc, half)
    keep = (contact & inside).any(1) | ~contact.any(1)
    out = np.where(keep[:, None], point, np.where(contact[:, :1], clamped[:, 0], clamped[:, 1]))
    hull = np.flatnonzero(contact[:, 0] & contact[:, 1] & ~keep)
    if hull.size:  # the hull of both soles' corners, only for the robots that need it
        out[hull] = _hull_clip(*(np.take(v, hull, 0) for v in (point, centres, cs, nc)), half)
    return out


def _hull_clip(
    p: NDArray[np.float64],
    centres: NDArray[np.float64],
    cs: NDArray[np.float64],
    nc: NDArray[np.float64],
    half: NDArray[np.float64],
) -> NDArray[np.float64]:
    """(M, 2) closest points to ``p`` (M, 2) in the hulls of both (shrunk) soles.

    A point surely inside (the directions from it to the corners leave no angular gap near π
    or above, as they would from outside or on the boundary) stays; the hull's edges decide for
    the others."""
    corners = centres[:, :, None] + _SX[:, None] * half[0] * cs[:, :, None]
    corners = corners + _SY[:, None] * half[1] * nc[:, :, None]  # (M, 2, 4, 2)
    v = corners - p[:, None, None]
    ang = np.arctan2(v[..., 1], v[..., 0]).reshape(-1, 8)
    ang.sort(1)
    gap = np.maximum((ang[:, 1:] - ang[:, :-1]).max(1), ang[:, 0] + 2 * np.pi - ang[:, -1])
    far = np.flatnonzero(gap >= np.pi - 1e-9)
    if not far.size:
        return p
    p = p.copy()
    corners = corners[far].reshape(-1, 8, 2)
    p[far] = _hull_closest(p[far], corners[..., 0], corners[..., 1])
    return p


def _hull_closest(
    p: NDArray[np.float64], x: NDArray[np.float64], y: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(M, 2) closest points to ``p`` (M, 2) in the convex hulls of two soles' corners with
    coordinates ``x``, ``y`` (M, 8) (corners 0–3 and 4–7 each counter-clockwise)."""
    m = len(p)
    dx = (x[:, None, :] - x[:, :, None]).reshape(m, 64)  # [i * 8 + j] = P_j − P_i
    dy = (y[:, None, :] - y[:, :, None]).reshape(m, 64)
    ex, ey = np.take(dx, _EDGES4, 1), np.take(dy, _EDGES4, 1)  # (M, 160)
    wx, wy = np.take(dx, _TESTS, 1), np.take(dy, _TESTS, 1)
    cross = ex * wy - ey * wx
    den = ex * ex + ey * ey
    on = cross > _COLLINEAR
    near = np.abs(cross) <= _COLLINEAR
    if near.any():  # nearly collinear corners count when on the segment
        dot = ex * wx + ey * wy
        on |= near & (dot >= 0) & (dot <= den)
    edge = on.reshape(m, 40, 4).all(-1) & (den[:, ::4] > 0)  # (M, 40)
    ex, ey, den = ex[:, ::4], ey[:, ::4], den[:, ::4]
    ax, ay = np.take(x, _STARTS, 1), np.take(y, _STARTS, 1)  # (M, 40) start corners
    rx, ry = p[:, :1] - ax, p[:, 1:] - ay
    outside = (edge & (ex * ry - ey * rx < 0)).any(1)
    if not outside.any():
        return p
    # the closest point over the hull edges (kept for the robots outside their hull)
    u = (rx * ex + ry * ey) / np.where(den == 0, 1.0, den)
    u = np.minimum(np.maximum(u, 0.0), 1.0)
    qx, qy = ax + u * ex, ay + u * ey
    px, py = p[:, :1], p[:, 1:]
    d = np.where(edge, (px - qx) * (px - qx) + (py - qy) * (py - qy), np.inf)
    # a tie goes to the first edge counter-clockwise from the lexicographically smallest corner:
    # the edges' directions increase from there through (−π/2, 3π/2]
    ang = np.arctan2(ey, ex)
    ang = np.where(ang <= -0.5 * np.pi, ang + 2 * np.pi, ang)
    best = np.where(d == d.min(1, keepdims=True), ang, np.inf).argmin(1)[:, None]
    q = np.concatenate([np.take_along_axis(qx, best, 1), np.take_along_axis(qy, best, 1)], 1)
    return np.where(outside[:, None], q, p)


def clip_to_support_batch(
    point: NDArray[np.float64],
    centres: NDArray[np.float64],
    yaws: NDArray[np.float64],
    half_size: NDArray[np.float64],
    contact: NDArray[np.bool_],
    margin: float,
) -> NDArray[np.float64]:
    """Closest points to ``point`` in the convex hulls of the soles in contact, shrunk by margin.

    Args:
        point: (N, 2) points (m, world).
        centres: (N, 2, 2) or (N, 2, 3) sole centres of the left and right foot (m, world; only
            x and y are used).
        yaws: (N, 2) feet yaws (rad).
        half_size: (2,) sole half length and width (m).
        contact: (N, 2) which soles count.
        margin: the hull shrinks by this much on every sole edge (m).

    Returns:
        (N, 2) closest points (m); ``point`` itself for a robot with no sole in contact.

    Raises:
        ValueError: on shapes that do not match.
    """
    p = np.asarray(point, dtype=float)
    cen = np.asarray(centres, dtype=float)
    yaw = np.asarray(yaws, dtype=float)
    con = np.asarray(contact, dtype=bool)
    n = p.shape[0] if p.ndim == 2 else -1
    if p.shape != (n, 2) or cen.shape[:2] != (n, 2) or cen.shape[2:] not in ((2,), (3,)):
        raise ValueError(f"point (N, 2) and centres (N, 2, 2|3), got {p.shape} and {cen.shape}")
    if yaw.shape != (n, 2) or con.shape != (n, 2):
        raise ValueError(f"yaws and contact must be ({n}, 2), got {yaw.shape} and {con.shape}")
    half = np.maximum(np.asarray(half_size, dtype=float) - margin, 0.0)
    if half.shape != (2,):
        raise ValueError(f"half_size must have shape (2,), got {half.shape}")
    cs, nc = sole_frames(yaw)
    return support_clip(p, cen[..., :2], cs, nc, con, half)


def clip_to_support(
    point: NDArray[np.float64],
    centres: NDArray[np.float64],
    yaws: NDArray[np.float64],
    half_size: NDArray[np.float64],
    contact: NDArray[np.bool_],
    margin: float,
) -> NDArray[np.float64]:
    """One robot's :func:`clip_to_support_batch`: the closest point to ``point`` (2,) (m).

    Args:
        centres: (2, 2) sole centres (m); yaws: (2,) (rad); half_size: (2,) sole half length and
            width (m); contact: (2,) which soles count; margin (m).
    """
    return clip_to_support_batch(
        np.asarray(point, dtype=float)[None],
        np.asarray(centres, dtype=float)[None],
        np.asarray(yaws, dtype=float)[None],
        half_size,
        np.asarray(contact, dtype=bool)[None],
        margin,
    )[0]
