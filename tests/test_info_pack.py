"""Packed vector infos (lipgym.envs.info_pack): the infos merge_infos gives, through a pipe."""

from __future__ import annotations

import pickle

import gymnasium as gym
import numpy as np

from lipgym.envs.info_pack import InfoMerger, pack_infos, unpack_infos
from lipgym.envs.vector_env import G1WalkVectorEnv
from lipgym.envs.vector_infos import merge_infos


def _same_value(x, y) -> None:
    if isinstance(x, dict):
        assert isinstance(y, dict)
        _assert_same(x, y)
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray) and x.dtype == y.dtype and x.shape == y.shape
        if x.dtype == object:
            for u, v in zip(x, y, strict=True):
                _same_value(u, v)
        else:
            np.testing.assert_array_equal(x, y)
    else:
        assert x == y


def _assert_same(a: dict, b: dict) -> None:
    """The same keys in the same order, dtypes, shapes and values, recursively."""
    assert list(a) == list(b)
    for key in a:
        _same_value(a[key], b[key])


def _piped(packed):
    return pickle.loads(pickle.dumps(packed, protocol=pickle.HIGHEST_PROTOCOL))


def test_packed_infos_merge_as_merge_infos_through_episode_ends():
    """Two robot groups of the push env, episodes ending and restarting (final_obs and
    final_info present on some steps): the merged packs are merge_infos' infos on every step,
    and an unchanged schema is sent as None."""
    sizes = [2, 3]
    envs = [
        gym.make_vec(
            "lipgym/G1WalkPush-v0",
            num_envs=m,
            vectorization_mode="vector_entry_point",
            num_workers=1,
            max_episode_steps=12,
            autoreset_mode=gym.vector.AutoresetMode.SAME_STEP,
        )
        for m in sizes
    ]
    assert all(isinstance(env, G1WalkVectorEnv) for env in envs)
    for k, env in enumerate(envs):
        env.reset(seed=10 * k)
    merger = InfoMerger(sizes)
    sent = [None, None]
    rng = np.random.default_rng(0)
    schema_changes = ends = whole = 0
    for _ in range(30):
        infos, parts = [], []
        for k, env in enumerate(envs):
            a = rng.normal(0.0, 0.1, env.action_space.shape).astype(np.float32)
            *_, info = env.step(a)
            infos.append(info)
            schema, blocks, objects = pack_infos(info, sizes[k])
            if schema == sent[k]:
                schema = None
            else:
                sent[k] = schema
                schema_changes += 1
            parts.append(_piped((schema, blocks, objects)))
        ends += "final_info" in infos[0] or "final_info" in infos[1]
        expected = merge_infos(infos, [0, sizes[0]], sum(sizes))
        packs = merger.packs(parts)
        merged = merger.merge(packs)
        whole += merged is not None
        if merged is None:  # the groups' schemas differ this step: merged group by group
            merged = merge_infos(
                [unpack_infos(p, m) for p, m in zip(packs, sizes, strict=True)],
                [0, sizes[0]],
                sum(sizes),
            )
        _assert_same(merged, expected)
    assert ends > 0 and 2 < schema_changes < 60 and whole > 20


def test_differing_schemas_are_not_merged_as_one():
    a = {"x": np.arange(2.0), "_x": np.ones(2, dtype=bool)}
    b = {"y": np.arange(3), "_y": np.ones(3, dtype=bool)}
    merger = InfoMerger([2, 3])
    packs = merger.packs([pack_infos(a, 2), pack_infos(b, 3)])
    assert merger.merge(packs) is None
    merged = merge_infos(
        [unpack_infos(p, m) for p, m in zip(packs, [2, 3], strict=True)], [0, 2], 5
    )
    _assert_same(merged, merge_infos([a, b], [0, 2], 5))


def test_missing_masks_and_shapes_rebuild_as_merge_infos():
    """Leaves of several columns and dtypes, a key without its mask, a nested dict: the
    packed merge is merge_infos' result (keys in its order, a False mask added)."""
    rng = np.random.default_rng(1)

    def part(m):
        return {
            "nested": {"v": rng.normal(size=m), "_v": np.ones(m, dtype=bool)},
            "pos": rng.normal(size=(m, 2, 3)),
            "count": rng.integers(0, 9, size=m),
            "name": np.array(["a"] * m, dtype=object),
            "_name": np.ones(m, dtype=bool),
        }

    parts = [part(1), part(4)]
    merger = InfoMerger([1, 4])
    merged = merger.merge(merger.packs([_piped(pack_infos(p, len(p["count"]))) for p in parts]))
    expected = merge_infos(parts, [0, 1], 5)
    assert "_pos" in expected and list(expected).index("nested") < list(expected).index("_pos")
    _assert_same(merged, expected)
    assert merged["pos"].flags.c_contiguous


def test_infos_that_are_not_arrays_of_the_group_are_not_packed():
    assert pack_infos({"x": [1.0, 2.0]}, 2) is None
    assert pack_infos({"x": np.zeros(3)}, 2) is None
    assert pack_infos({"x": {}}, 2) is None
    merger = InfoMerger([2])
    try:
        merger.packs([(None, (), ())])
    except RuntimeError as exc:
        assert "before their schema" in str(exc)
    else:
        raise AssertionError("a pack without a known schema was accepted")


def test_a_schema_sent_in_a_failed_step_is_kept(monkeypatch):
    """A worker whose step succeeds while another's fails has sent its schema; the next step
    sends None for it, and the main process still unpacks its infos."""
    from lipgym.envs.vector_workers import G1WalkWorkersVectorEnv

    step = G1WalkVectorEnv.step

    def failing_once(self, actions):
        if self.num_envs == 3 and not getattr(self, "_failed", False):
            self._failed = True
            raise RuntimeError("a failure of this worker's first step")
        return step(self, actions)

    monkeypatch.setattr(G1WalkVectorEnv, "step", failing_once)  # the forked workers inherit it
    env = G1WalkWorkersVectorEnv(5, num_workers=2)
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape, dtype=np.float32)
        try:
            env.step(zero)
        except RuntimeError as exc:
            assert "first step" in str(exc)
        else:
            raise AssertionError("the worker's failure was not raised")
        info = env.step(zero)[4]
        dt = 0.02  # the env step (s)
        np.testing.assert_allclose(info["time"][:3] + dt, info["time"][3:].mean(), atol=1e-9)
        assert info["_time"].all() and info["reward_terms"]["_alive"].all()
    finally:
        env.close()


def test_groups_sending_dicts_and_packs_merge_as_merge_infos():
    """A group whose infos cannot be packed sends them as they are; beside a packed group the
    worker env's merge is merge_infos' of the two."""
    from lipgym.envs.vector_workers import G1WalkWorkersVectorEnv

    a = {"x": np.arange(2.0), "_x": np.ones(2, dtype=bool), "terms": {}}
    b = {"x": np.arange(3.0), "_x": np.ones(3, dtype=bool), "y": np.ones((3, 2))}
    assert pack_infos(a, 2) is None
    env = G1WalkWorkersVectorEnv.__new__(G1WalkWorkersVectorEnv)
    env._sizes, env._starts, env.num_envs, env._infos = [2, 3], [0, 2], 5, InfoMerger([2, 3])
    merged = env._merge_step_infos([("dict", a), ("packed", *_piped(pack_infos(b, 3)))])
    expected = merge_infos([a, b], [0, 2], 5)
    assert sorted(merged) == sorted(expected)
    for key in expected:
        _same_value(merged[key], expected[key])
