"""Probe: compiled code calling MuJoCo directly, against the Python bindings (bits and times).

    pip install numba   # not a lipgym dependency
    python benchmarks/probe_compiled_mujoco.py [--robots 8] [--reps 2000]

One iteration of the whole-body IK's MuJoCo work for each of a batch of G1 robots
(:class:`lipgym.control.ik_batch.BatchWholeBodyIK`): ``mj_kinematics`` and ``mj_comPos``, the
CoM Jacobian (``mj_jacSubtreeCom``) and the pelvis and feet Jacobians (``mj_jacBody``), and the
three orientation errors (``mju_subQuat``, then ``mju_rotVecQuat`` into the world). Once as the
IK calls it, from Python through the bindings, robot by robot; once from one numba kernel that
calls ``libmujoco`` through ``ctypes`` with the ``MjModel``/``MjData`` addresses the bindings
expose (``_address``). It prints whether the two give the same bits (kinematics, CoM,
Jacobians, errors) and the time per robot of each. The states are the nominal crouch with
N(0, 0.05) rad on every joint, one per robot.

A probe of the route a compiled controller would take (docs/benchmarks.md): what the calls
cost without the interpreter between them, and that compiled code sees the same MuJoCo. Not a
part of lipgym.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import sys
import time

import numpy as np


def _lib_functions():
    """``ctypes`` handles of the MuJoCo C functions the probe calls."""
    import mujoco

    folder = os.path.dirname(mujoco.__file__)
    name = next(f for f in sorted(os.listdir(folder)) if f.startswith("libmujoco.so"))
    lib = ctypes.CDLL(os.path.join(folder, name))
    ptr, i32 = ctypes.c_void_p, ctypes.c_int
    sig = {
        "mj_kinematics": [ptr, ptr],
        "mj_comPos": [ptr, ptr],
        "mj_jacSubtreeCom": [ptr, ptr, ptr, i32],
        "mj_jacBody": [ptr, ptr, ptr, ptr, i32],
        "mju_subQuat": [ptr, ptr, ptr],
        "mju_rotVecQuat": [ptr, ptr, ptr],
    }
    out = {}
    for fname, args in sig.items():
        f = getattr(lib, fname)
        f.argtypes, f.restype = args, None
        out[fname] = f
    return out


def _kernel(f):
    """The numba kernel: for each robot k, the IK iteration's calls (see the module docstring);
    ``datas`` the MjData addresses, ``jac`` (K, 6, 3, nv), ``des`` (K, 3, 4) desired quaternions,
    ``cur`` (K, 3) addresses of the current ones (``xquat`` rows), ``res``/``err`` (K, 3, 3)."""
    import numba

    kin, com, jsub, jbody = (
        f["mj_kinematics"],
        f["mj_comPos"],
        f["mj_jacSubtreeCom"],
        f["mj_jacBody"],
    )
    sub, rot = f["mju_subQuat"], f["mju_rotVecQuat"]

    @numba.njit
    def run(m, datas, bodies, jac, des, cur, res, err, reps):  # pragma: no cover - compiled
        pelvis, left, right = bodies[0], bodies[1], bodies[2]
        for _ in range(reps):
            for k in range(datas.shape[0]):
                d = datas[k]
                kin(m, d)
                com(m, d)
                j = jac[k]
                jsub(m, d, j[0].ctypes.data, pelvis)
                jbody(m, d, 0, j[1].ctypes.data, pelvis)
                jbody(m, d, j[2].ctypes.data, j[3].ctypes.data, left)
                jbody(m, d, j[4].ctypes.data, j[5].ctypes.data, right)
                for b in range(3):
                    sub(res[k, b].ctypes.data, des[k, b].ctypes.data, cur[k, b])
                    rot(err[k, b].ctypes.data, res[k, b].ctypes.data, cur[k, b])

    return run


def probe(robots: int, reps: int) -> dict:
    """Run the probe; returns ``same_bits`` and the µs per robot of both ways."""
    import mujoco

    from lipgym.robots import G1, load_model

    robot = load_model(G1)
    model = robot.model
    nv = model.nv
    bodies = np.array([robot.pelvis_id, *(leg.foot_body_id for leg in robot.legs)], np.int32)
    rng = np.random.default_rng(0)
    sides = []
    for _ in range(2):  # [bindings, compiled], the same states
        sides.append([mujoco.MjData(model) for _ in range(robots)])
    for k in range(robots):
        q = robot.crouch_qpos.copy()
        q[7:] += 0.05 * rng.standard_normal(model.nq - 7)
        for datas in sides:
            datas[k].qpos[:] = q
    des = rng.standard_normal((robots, 3, 4))
    des /= np.linalg.norm(des, axis=2, keepdims=True)
    jac = [np.zeros((robots, 6, 3, nv)) for _ in sides]
    res = [np.zeros((robots, 3, 3)) for _ in sides]
    err = [np.zeros((robots, 3, 3)) for _ in sides]

    py_datas = sides[0]
    cur_v = [[py_datas[k].xquat[b] for b in bodies] for k in range(robots)]
    kin, com = mujoco.mj_kinematics, mujoco.mj_comPos
    jsub, jbody = mujoco.mj_jacSubtreeCom, mujoco.mj_jacBody
    sub, rot = mujoco.mju_subQuat, mujoco.mju_rotVecQuat
    pelvis, left, right = (int(b) for b in bodies)
    # views built once, as the IK keeps them
    jac_v = [tuple(jac[0][k]) for k in range(robots)]
    quat_v = [
        [(res[0][k, b], des[k, b], cur_v[k][b], err[0][k, b]) for b in range(3)]
        for k in range(robots)
    ]

    def python(n_reps: int) -> None:
        for _ in range(n_reps):
            for d, (j0, j1, j2, j3, j4, j5), quats in zip(py_datas, jac_v, quat_v, strict=True):
                kin(model, d)
                com(model, d)
                jsub(model, d, j0, pelvis)
                jbody(model, d, None, j1, pelvis)
                jbody(model, d, j2, j3, left)
                jbody(model, d, j4, j5, right)
                for r, q_des, q_cur, e in quats:
                    sub(r, q_des, q_cur)
                    rot(e, r, q_cur)

    nb_datas = sides[1]
    addresses = np.array([d._address for d in nb_datas], dtype=np.uint64)
    quat_size = np.dtype(np.float64).itemsize * 4
    cur = np.array(
        [[d.xquat.ctypes.data + int(b) * quat_size for b in bodies] for d in nb_datas],
        dtype=np.uint64,
    )
    run = _kernel(_lib_functions())

    def compiled(n_reps: int) -> None:
        run(model._address, addresses, bodies, jac[1], des, cur, res[1], err[1], n_reps)

    python(1)
    compiled(1)  # compiles
    same = all(
        np.array_equal(getattr(a, f), getattr(b, f))
        for a, b in zip(py_datas, nb_datas, strict=True)
        for f in ("xpos", "xquat", "xmat", "subtree_com", "cinert", "cdof")
    )
    same = same and all(np.array_equal(x[0], x[1]) for x in (jac, res, err))
    times: dict[str, list[float]] = {"python": [], "compiled": []}
    for _ in range(3):  # interleaved rounds
        for name, fn in (("python", python), ("compiled", compiled)):
            tic = time.perf_counter()
            fn(reps)
            times[name].append((time.perf_counter() - tic) / reps / robots * 1e6)
    out = {"same_bits": bool(same)}
    out.update({f"{k}_us": float(np.median(v)) for k, v in times.items()})
    return out


def main(argv: list[str] | None = None) -> dict:
    """CLI entry point; prints the probe's table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=8, help="robots in the batch, >= 1 (8)")
    ap.add_argument("--reps", type=int, default=2000, help="repetitions per round, >= 1 (2000)")
    args = ap.parse_args(argv)
    for name in ("robots", "reps"):
        if getattr(args, name) < 1:
            ap.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    try:
        import numba
    except ImportError:
        sys.exit("this probe needs numba (pip install numba); it is not a lipgym dependency")
    out = probe(args.robots, args.reps)
    print(f"{args.robots} robots, numba {numba.__version__}, medians of 3 interleaved rounds")
    print(f"same bits (kinematics, CoM, Jacobians, errors): {out['same_bits']}")
    rows = (
        ("one IK iteration's MuJoCo calls, through the bindings", out["python_us"]),
        ("the same calls from one compiled kernel (ctypes)", out["compiled_us"]),
    )
    for label, value in rows:
        print(f"{label:56s} {value:7.2f} µs/robot")
    return out


if __name__ == "__main__":
    main()
