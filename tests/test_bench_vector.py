"""benchmarks/bench_vector.py's replayed bound: the recorded walk, stepped again alone, is the
env's own physics (its final states bit for bit), on one thread and on two."""

from __future__ import annotations

import numpy as np
import pytest


@pytest.fixture(scope="module")
def bench():
    import bench_vector  # benchmarks/ is on pytest's pythonpath (pyproject.toml)

    return bench_vector


@pytest.fixture(scope="module")
def pushed(bench):
    """4 robots of the pushed env (randomized models, latency, pushes), 200 recorded steps."""
    return bench.record_walk(200, n=4, env_id="lipgym/G1WalkPush-v0")


def test_record_holds_every_tick(bench, pushed):
    assert len(pushed.models) == len(pushed.starts) == len(pushed.finals) == 4
    assert all(len(t) == len(pushed.ticks[0]) for t in pushed.ticks)
    assert len(pushed.ticks[0]) == 200 * 2  # two controller ticks per env step
    ctrl, forces = pushed.ticks[0][0]
    assert ctrl.shape == (pushed.models[0].nu,) and len(forces) == 5  # 5 substeps per tick
    # the replay below covers pushes: some substeps carry a force
    assert any(any(f) for log in pushed.ticks for _, forces in log for f in forces)


@pytest.mark.parametrize("threads", [1, 2])
def test_replay_ends_on_the_env_states(bench, pushed, threads):
    seconds, same = bench.replay_walk(pushed, threads)
    assert same
    assert seconds > 0.0


def test_replay_sees_a_changed_control(bench, pushed):
    """The bit-for-bit check can fail: one control nudged on one tick leaves the trajectory."""
    ticks = [list(t) for t in pushed.ticks]
    ctrl, forces = ticks[2][10]
    ticks[2][10] = (ctrl + np.where(np.arange(ctrl.size) == 0, 1e-6, 0.0), forces)
    changed = bench.WalkRecord(**{**vars(pushed), "ticks": ticks})
    _, same = bench.replay_walk(changed, 1)
    assert not same
