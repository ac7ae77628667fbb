"""Probe: the plan reference's polynomial core compiled, against the Python-float path.

    pip install numba   # not a lipgym dependency
    python benchmarks/probe_compiled_reference.py [--robots 8] [--samples 2000]

The core of :meth:`lipgym.gait.walking_plan.WalkingPlan.reference` for a batch of robots, each
on its own plan: the CoM position, velocity and acceleration of each axis (the bounded CoM,
eq. 11 and 10 of the paper: the polynomial part plus the two exponential terms) and the ZMP
reference, packed once into padded arrays and evaluated by one numba kernel. It prints how
many of the kernel's values differ in any bit from ``BoundedCoM.state`` and the ZMP's own
evaluation at random instants, and the time per batch of the kernel, of that Python-float core
and of the whole Python reference (swings, phase, next footsteps and the assembly included).
The robots walk ``G1WalkPush-v0``'s controller under N(0, 0.14) actions first, so their plans
differ. A probe of what compiling one piece would gain (docs/benchmarks.md), not a part of
lipgym: it reads private fields of the plan's objects.
"""

from __future__ import annotations

import argparse
import sys
import timeit

import numpy as np


def _packed(plans: list) -> dict[str, np.ndarray]:
    """The CoM and ZMP pieces of each plan, padded to the longest: breaks (+inf past the last),
    coefficients highest degree first (leading zeros), the exponential terms' weights."""
    n = len(plans)
    pieces = max(len(c._breaks_list) for p in plans for c in p.com)
    deg = max(c._pos.shape[1] for p in plans for c in p.com)
    zdeg = max(z.coeffs.shape[1] for p in plans for z in p.zmp)
    zpieces = max(len(z._breaks_list) for p in plans for z in p.zmp)
    out = {
        "brk": np.full((n, 2, pieces), np.inf),
        "pos": np.zeros((n, 2, pieces, deg)),
        "vel": np.zeros((n, 2, pieces, deg)),
        "acc": np.zeros((n, 2, pieces, deg)),
        "d": np.zeros((n, 2, pieces)),
        "h": np.zeros((n, 2, pieces)),
        "s": np.zeros((n, 2, pieces)),
        "zbrk": np.full((n, 2, zpieces), np.inf),
        "zc": np.zeros((n, 2, zpieces, zdeg)),
    }
    for i, plan in enumerate(plans):
        for a in range(2):
            c, z = plan.com[a], plan.zmp[a]
            m, k = len(c._breaks_list), c._pos.shape[1]
            out["brk"][i, a, :m] = c._breaks_list
            for key, rows in (("pos", c._pos), ("vel", c._vel), ("acc", c._acc)):
                out[key][i, a, :m, deg - k :] = rows[:, ::-1]
            out["d"][i, a, :m] = c._d_list
            out["h"][i, a, :m] = c._h_list
            out["s"][i, a, :m] = c._s_list
            zm, zk = len(z._breaks_list), z.coeffs.shape[1]
            out["zbrk"][i, a, :zm] = z._breaks_list
            out["zc"][i, a, :zm, zdeg - zk :] = z.coeffs[:, ::-1]
    return out


def _kernel(numba):
    @numba.njit
    def core(t, brk, pos, vel, acc, d, h, s, zbrk, zc, om, out):
        """out[i, a] = (position, velocity, acceleration, ZMP) of robot i, axis a at t[i]."""
        for i in range(t.shape[0]):
            ti = t[i]
            for a in range(2):
                j = 0
                while j + 1 < brk.shape[2] and brk[i, a, j + 1] <= ti:
                    j += 1
                tau = ti - brk[i, a, j]
                eu = d[i, a, j] * np.exp(-om * (h[i, a, j] - tau)) if d[i, a, j] != 0.0 else 0.0
                es = s[i, a, j] * np.exp(-om * tau)
                p = v = c = 0.0
                for k in range(pos.shape[3]):
                    p = p * tau + pos[i, a, j, k]
                    v = v * tau + vel[i, a, j, k]
                    c = c * tau + acc[i, a, j, k]
                out[i, a, 0] = p + 0.5 * (eu + es)
                out[i, a, 1] = v + 0.5 * om * (eu - es)
                out[i, a, 2] = c + 0.5 * om * om * (eu + es)
                j = 0
                while j + 1 < zbrk.shape[2] and zbrk[i, a, j + 1] <= ti:
                    j += 1
                tau = ti - zbrk[i, a, j]
                z = 0.0
                for k in range(zc.shape[3]):
                    z = z * tau + zc[i, a, j, k]
                out[i, a, 3] = z

    return core


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--robots", type=int, default=8, help="robots in the batch, >= 1")
    p.add_argument("--samples", type=int, default=2000, help="random instants compared, >= 1")
    args = p.parse_args(argv)
    if args.robots < 1 or args.samples < 1:
        p.error("--robots and --samples must be >= 1")
    try:
        import numba
    except ImportError:
        print("this probe needs numba: pip install numba", file=sys.stderr)
        return 2
    import gymnasium as gym

    import lipgym  # noqa: F401

    n = args.robots
    venv = gym.make_vec(
        "lipgym/G1WalkPush-v0",
        num_envs=n,
        vectorization_mode="vector_entry_point",
        num_workers=1,
        num_threads=1,
    )
    rng = np.random.default_rng(0)
    venv.reset(seed=0)
    for _ in range(40):
        a = np.clip(rng.normal(0.0, 0.14, venv.action_space.shape), -1.0, 1.0)
        venv.step(a.astype(np.float32))
    batch = venv.unwrapped.envs[0].controller.batch
    plans = [batch.planners[i].plan for i in range(n)]
    venv.close()
    packed = _packed(plans)
    om = plans[0].com[0].omega
    core = _kernel(numba)
    out = np.empty((n, 2, 4))
    t0 = np.array([max(p.t_start, 0.0) for p in plans])

    def compiled(ts: np.ndarray) -> np.ndarray:
        core(ts, *packed.values(), om, out)
        return out

    def python(ts: np.ndarray) -> np.ndarray:
        ref = np.empty((n, 2, 4))
        for i, plan in enumerate(plans):
            for a in range(2):
                ref[i, a, :3] = plan.com[a].state(float(ts[i]))
                ref[i, a, 3] = plan.zmp[a](float(ts[i]))
        return ref

    compiled(t0 + 0.01)  # compiles
    differ = 0
    for _ in range(args.samples):
        ts = t0 + rng.uniform(0.0, 3.0, n)
        differ += int(np.count_nonzero(compiled(ts).view(np.int64) != python(ts).view(np.int64)))
    ts = t0 + 0.5
    reps = 20_000

    def references() -> list:
        return [p.reference(float(t)) for p, t in zip(plans, ts, strict=True)]

    def per_batch(fn, number: int) -> float:
        return min(timeit.repeat(fn, number=number, repeat=3)) / number * 1e6

    rows = [
        ("values that differ in any bit", differ, f"of {args.samples * n * 8}"),
        ("compiled core, µs per batch", per_batch(lambda: compiled(ts), reps), ""),
        ("Python-float core, µs per batch", per_batch(lambda: python(ts), reps // 4), ""),
        ("whole Python reference, µs per batch", per_batch(references, reps // 8), ""),
    ]
    print(f"{n} robots, numba {numba.__version__}")
    for name, value, note in rows:
        shown = f"{value:>10d}" if isinstance(value, int) else f"{value:>10.2f}"
        print(f"{name:<40}{shown}  {note}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
