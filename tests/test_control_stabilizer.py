"""The LIP tracking stabilizer: N robots batched equal N single robots bit for bit, the support
polygon clipping against a monotone-chain reference, reset by mask, shapes and bad inputs."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from lipgym.control.stabilizer import (
    BatchStabilizer,
    Stabilizer,
    StabilizerConfig,
    StabilizerState,
    clip_to_support,
)
from lipgym.control.support import clip_to_support_batch

HALF = np.array([0.085, 0.03])
DT = 0.01
OMEGA = math.sqrt(9.81 / 0.7)
CFG = StabilizerConfig(dcm_gain=4.0)


def _fields(out) -> list[str]:
    return [f.name for f in dataclasses.fields(out)]


# ---------------------------------------------------------------- one robot's inputs
#: (contacts, normal forces (N), measured ZMP is NaN, DCM error (m)): double support with the
#: ZMP between the feet, left-only with the ZMP off the sole, right-only without a measured
#: ZMP, double support with an unloaded right foot and the ZMP far outside the hull, and no
#: contact at all
PHASES = [
    ((True, True), (320.0, 290.0), False, (0.0, 0.0)),
    ((True, False), (610.0, 0.0), False, (0.03, 0.02)),
    ((False, True), (0.0, 600.0), True, (0.01, -0.01)),
    ((True, True), (590.0, 5.0), False, (0.12, -0.2)),
    ((False, False), (0.0, 0.0), False, (0.0, 0.0)),
]


def _robot_inputs(rng: np.random.Generator, phase: int) -> dict:
    """A plausible tick of one robot in support phase ``phase`` (world frame, SI units)."""
    contact, fz, no_zmp, dcm_err = PHASES[phase]
    x0 = rng.normal(0.0, 0.05)
    soles = np.array([[x0 + 0.1 * rng.random(), 0.1, 0.0], [x0, -0.1, 0.0]])
    soles[:, :2] += rng.normal(0.0, 0.005, (2, 2))
    yaws = rng.normal(0.0, 0.15, 2)
    stance = soles[:, :2][list(contact)].mean(0) if any(contact) else soles[:, :2].mean(0)
    zmp_ref = stance + rng.normal(0.0, 0.005, 2)
    dcm_ref = zmp_ref + rng.normal(0.0, 0.01, 2)
    com = np.array([*(dcm_ref + rng.normal(0.0, 0.01, 2)), 0.7])
    com_vel = rng.normal(0.0, 0.1, 3)
    com_vel[:2] += OMEGA * (np.array(dcm_err) + dcm_ref - com[:2])  # ξ − ξ_ref ≈ dcm_err
    fzs = np.array(fz) + rng.normal(0.0, 3.0, 2) * (np.array(fz) > 10)
    force = np.concatenate([rng.normal(0.0, 10.0, (2, 2)), fzs[:, None]], 1)
    zmp = np.full(2, np.nan) if no_zmp else zmp_ref + rng.normal(0.0, 0.01, 2)
    return dict(
        zmp_ref=zmp_ref,
        dcm_ref=dcm_ref,
        com=com,
        com_vel=com_vel,
        contact_plan=np.array(contact),
        sole_centres=soles,
        foot_yaws=yaws,
        foot_fz=fzs,
        foot_force=force,
        foot_torque=rng.normal(0.0, 4.0, (2, 3)),
        zmp_measured=zmp,
        pelvis_tilt=rng.normal(0.0, 0.02, 2),
        pelvis_tilt_rate=rng.normal(0.0, 0.1, 2),
    )


def _stacked(ticks: list[dict]) -> dict:
    return {k: np.stack([t[k] for t in ticks]) for k in ticks[0]}


def test_batched_robots_equal_single_robots_bit_for_bit():
    rng = np.random.default_rng(3)
    n = len(PHASES)
    batch = BatchStabilizer(CFG, HALF, DT, n)
    singles = [Stabilizer(CFG, HALF, DT) for _ in range(n)]
    clipped = np.zeros(n, dtype=bool)
    for _ in range(20):
        ticks = [_robot_inputs(rng, i) for i in range(n)]
        out = batch.step(omega=OMEGA, **_stacked(ticks))
        for i, (single, tick) in enumerate(zip(singles, ticks, strict=True)):
            one = single.step(omega=OMEGA, **tick)
            for name in _fields(one):
                got, want = getattr(out, name)[i], getattr(one, name)
                assert np.array_equal(got, want), (i, name, got, want)
            assert np.array_equal(batch.state.values[i], single.batch.state.values[0])
            gain = 1.0 + CFG.dcm_gain / OMEGA
            zd = tick["zmp_ref"] + gain * (
                tick["com"][:2] + tick["com_vel"][:2] / OMEGA - tick["dcm_ref"]
            )
            clipped[i] |= not np.array_equal(one.zmp_desired, zd)
        assert np.all(np.isfinite(out.com_offset)) and np.all(np.isfinite(out.ankle_offsets))
    # the phases did what they say: the far ZMP was clipped, no contact leaves it alone
    assert clipped[1] and clipped[3] and not clipped[4]
    # an unloaded foot's angles only leak (from zero: stay there), a loaded one's move
    assert np.all(batch.state.ankle[3, 1] == 0.0) and np.all(batch.state.ankle[1, 1] == 0.0)
    assert np.all(batch.state.ankle[3, 0] != 0.0) and np.all(batch.state.ankle[0] != 0.0)


def test_omega_per_robot_equals_a_shared_scalar():
    rng = np.random.default_rng(4)
    ticks = _stacked([_robot_inputs(rng, i) for i in range(len(PHASES))])
    a, b = (BatchStabilizer(CFG, HALF, DT, len(PHASES)) for _ in range(2))
    out_a = a.step(omega=OMEGA, **ticks)
    out_b = b.step(omega=np.full(len(PHASES), OMEGA), **ticks)
    for name in _fields(out_a):
        assert np.array_equal(getattr(out_a, name), getattr(out_b, name))


def test_output_shapes():
    rng = np.random.default_rng(5)
    n = len(PHASES)
    out = BatchStabilizer(CFG, HALF, DT, n).step(
        omega=OMEGA, **_stacked([_robot_inputs(rng, i) for i in range(n)])
    )
    shapes = {
        "zmp_desired": (n, 2),
        "cop_desired": (n, 2, 2),
        "force_ratio": (n,),
        "com_offset": (n, 2),
        "foot_dz": (n, 2),
        "ankle_offsets": (n, 2, 2),
        "hip_offsets": (n, 2, 2),
    }
    assert {k: getattr(out, k).shape for k in shapes} == shapes
    one = Stabilizer(CFG, HALF, DT).step(omega=OMEGA, **_robot_inputs(rng, 0))
    assert isinstance(one.force_ratio, float) and one.cop_desired.shape == (2, 2)


def test_reset_mask_zeroes_only_those_robots():
    rng = np.random.default_rng(6)
    n = len(PHASES)
    batch = BatchStabilizer(CFG, HALF, DT, n)
    for _ in range(5):
        out = batch.step(omega=OMEGA, **_stacked([_robot_inputs(rng, i) for i in range(n)]))
    before = batch.state.values.copy()
    kept_output = out.ankle_offsets.copy()
    mask = np.array([True, False, True, False, False])
    batch.reset(mask)
    assert np.all(batch.state.values[mask] == 0.0)
    assert np.array_equal(batch.state.values[~mask], before[~mask])
    assert np.any(before[mask] != 0.0)
    assert np.array_equal(out.ankle_offsets, kept_output)  # outputs do not alias the state
    # a reset robot goes on like a fresh one
    fresh = Stabilizer(CFG, HALF, DT)
    ticks = [_robot_inputs(rng, i) for i in range(n)]
    out = batch.step(omega=OMEGA, **_stacked(ticks))
    one = fresh.step(omega=OMEGA, **ticks[0])
    assert np.array_equal(out.com_offset[0], one.com_offset)
    assert np.array_equal(out.ankle_offsets[0], one.ankle_offsets)
    batch.reset()
    assert np.all(batch.state.values == 0.0)
    with pytest.raises(ValueError, match="mask"):
        batch.reset(np.ones(n + 1, dtype=bool))


def test_single_robot_state_reads_and_writes_the_batch():
    stab = Stabilizer(CFG, HALF, DT)
    stab.state = StabilizerState(ankle=np.full((2, 2), 0.01), dz=0.002, com_offset=np.ones(2))
    assert np.array_equal(stab.batch.state.values[0], [0.01] * 4 + [0.002, 1.0, 1.0])
    st = stab.state
    assert st.dz == 0.002 and np.array_equal(st.com_offset, [1.0, 1.0])
    st.ankle[0, 0] = 0.05  # a view
    assert stab.batch.state.ankle[0, 0, 0] == 0.05
    stab.reset()
    assert np.all(stab.state.ankle == 0.0) and stab.state.dz == 0.0


def test_disabled_passes_the_plan_through():
    rng = np.random.default_rng(7)
    tick = _stacked([_robot_inputs(rng, 0), _robot_inputs(rng, 1)])
    out = BatchStabilizer(dataclasses.replace(CFG, enabled=False), HALF, DT, 2).step(
        omega=OMEGA, **tick
    )
    assert np.array_equal(out.zmp_desired, tick["zmp_ref"])
    assert np.array_equal(out.cop_desired, tick["sole_centres"][:, :, :2])
    assert np.all(out.force_ratio == 0.5) and np.all(out.hip_offsets == 0.0)


@pytest.mark.parametrize(
    ("name", "bad"),
    [
        ("zmp_ref", np.zeros((4, 2))),
        ("com", np.zeros((5, 4))),
        ("sole_centres", np.zeros((5, 3, 3))),
        ("foot_torque", np.zeros((5, 2))),
        ("pelvis_tilt_rate", np.zeros(2)),
    ],
)
def test_bad_input_shapes_name_the_input(name, bad):
    rng = np.random.default_rng(8)
    tick = _stacked([_robot_inputs(rng, i) for i in range(5)])
    tick[name] = bad
    with pytest.raises(ValueError, match=name):
        BatchStabilizer(CFG, HALF, DT, 5).step(omega=OMEGA, **tick)


def test_bad_contacts_omega_and_construction():
    rng = np.random.default_rng(9)
    tick = _stacked([_robot_inputs(rng, i) for i in range(5)])
    stab = BatchStabilizer(CFG, HALF, DT, 5)
    with pytest.raises(ValueError, match="contact_plan"):
        stab.step(omega=OMEGA, **{**tick, "contact_plan": np.ones((5, 3), dtype=bool)})
    with pytest.raises(ValueError, match="omega"):
        stab.step(omega=np.full(4, OMEGA), **tick)
    for n in (0, 2.0, True):
        with pytest.raises(ValueError, match="n must be"):
            BatchStabilizer(CFG, HALF, DT, n)
    with pytest.raises(ValueError, match="dt"):
        BatchStabilizer(CFG, HALF, 0.0, 1)
    with pytest.raises(ValueError, match="sole_half_size"):
        BatchStabilizer(CFG, np.zeros(3), DT, 1)


# ---------------------------------------------------------------- support polygon
def _reference_clip(point, centres, yaws, half, contact, margin):
    """The closest point in the soles' hull with scalar math and a monotone-chain hull."""
    hx, hy = max(half[0] - margin, 0.0), max(half[1] - margin, 0.0)
    px, py = float(point[0]), float(point[1])
    boxes = []
    for i in (0, 1):
        if not contact[i]:
            continue
        c, s = math.cos(yaws[i]), math.sin(yaws[i])
        cx, cy = float(centres[i][0]), float(centres[i][1])
        lx, ly = c * (px - cx) + s * (py - cy), -s * (px - cx) + c * (py - cy)
        if abs(lx) <= hx and abs(ly) <= hy:
            return np.array([px, py])
        boxes.append((c, s, cx, cy, lx, ly))
    if not boxes:
        return np.array([px, py])
    if len(boxes) == 1:
        c, s, cx, cy, lx, ly = boxes[0]
        lx, ly = min(max(lx, -hx), hx), min(max(ly, -hy), hy)
        return np.array([cx + c * lx - s * ly, cy + s * lx + c * ly])
    pts = sorted(
        (cx + c * sx - s * sy, cy + s * sx + c * sy)
        for c, s, cx, cy, _, _ in boxes
        for sx, sy in ((hx, hy), (-hx, hy), (-hx, -hy), (hx, -hy))
    )

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    hull = []
    for chain in (pts, pts[::-1]):
        part: list = []
        for q in chain:
            while len(part) >= 2 and cross(part[-2], part[-1], q) <= 0:
                part.pop()
            part.append(q)
        hull += part[:-1]
    inside, best, best_d = True, (px, py), math.inf
    for k, a in enumerate(hull):
        b = hull[(k + 1) % len(hull)]
        ex, ey = b[0] - a[0], b[1] - a[1]
        if ex * (py - a[1]) - ey * (px - a[0]) < 0:
            inside = False
        den = ex * ex + ey * ey
        u = 0.0 if den == 0 else min(max(((px - a[0]) * ex + (py - a[1]) * ey) / den, 0.0), 1.0)
        q = (a[0] + u * ex, a[1] + u * ey)
        d = (px - q[0]) * (px - q[0]) + (py - q[1]) * (py - q[1])
        if d < best_d:
            best, best_d = q, d
    return np.array([px, py]) if inside else np.array(best)


@pytest.mark.parametrize("layout", ["random", "same_yaw", "aligned_yaw0", "overlapping"])
def test_support_clip_equals_a_monotone_chain_hull(layout):
    rng = np.random.default_rng(10)
    n = 3000
    cen = rng.uniform(-0.15, 0.15, (n, 2, 2))
    yaws = rng.uniform(-1.0, 1.0, (n, 2))
    contact = rng.random((n, 2)) < 0.8
    if layout == "same_yaw":
        yaws[:, 1] = yaws[:, 0]
    elif layout == "aligned_yaw0":  # exactly collinear front and back edges
        yaws[:] = 0.0
        cen[:, 1, 0] = cen[:, 0, 0]
    elif layout == "overlapping":
        cen[:, 1] = cen[:, 0] + rng.uniform(-0.02, 0.02, (n, 2))
    points = rng.uniform(-0.4, 0.4, (n, 2))
    got = clip_to_support_batch(points, cen, yaws, HALF, contact, 0.005)
    want = np.array(
        [
            _reference_clip(*a, HALF, c, 0.005)
            for *a, c in zip(points, cen, yaws, contact, strict=True)
        ]
    )
    assert np.array_equal(got, want)
    assert (~np.all(got == points, 1) & contact.all(1)).sum() > 100  # clipped to many hulls
    one = clip_to_support(points[0], cen[0], yaws[0], HALF, contact[0], 0.005)
    assert one.shape == (2,) and np.array_equal(one, got[0])


def test_support_clip_with_nearly_collinear_corners_is_within_rounding():
    """Equal yaws and the second sole exactly beside the first: the corners of the two sides
    are collinear up to rounding, which decides whether a monotone chain keeps the middle ones;
    the clipped point then differs by at most the rounding of the coordinates."""
    rng = np.random.default_rng(11)
    n = 3000
    yaw = rng.uniform(-1.0, 1.0, n)
    cen = rng.uniform(-0.15, 0.15, (n, 2, 2))
    cen[:, 1] = cen[:, 0] + 0.2 * np.stack([-np.sin(yaw), np.cos(yaw)], 1)
    yaws = np.stack([yaw, yaw], 1)
    contact = np.ones((n, 2), dtype=bool)
    points = rng.uniform(-0.4, 0.4, (n, 2))
    got = clip_to_support_batch(points, cen, yaws, HALF, contact, 0.005)
    want = np.array(
        [
            _reference_clip(*a, HALF, c, 0.005)
            for *a, c in zip(points, cen, yaws, contact, strict=True)
        ]
    )
    assert np.abs(got - want).max() <= 4e-16


def test_support_clip_bad_shapes():
    on = np.ones((3, 2), dtype=bool)
    with pytest.raises(ValueError, match="point"):
        clip_to_support_batch(np.zeros((3, 2)), np.zeros((2, 2, 2)), np.zeros((3, 2)), HALF, on, 0)
    with pytest.raises(ValueError, match="yaws"):
        clip_to_support_batch(np.zeros((3, 2)), np.zeros((3, 2, 2)), np.zeros(3), HALF, on, 0)
    with pytest.raises(ValueError, match="half_size"):
        clip_to_support_batch(
            np.zeros((3, 2)), np.zeros((3, 2, 2)), np.zeros((3, 2)), HALF[:1], on, 0
        )
