"""Vector infos packed for a worker's pipe: a few arrays where there were fifty.

A step of :class:`~lipgym.envs.vector_env.G1WalkVectorEnv` reports some fifty small info arrays
(Gymnasium's vector layout: each value with its ``_key`` mask, some of them nested), and pickling
costs a few microseconds per array on each side of the pipe. :func:`pack_infos` turns the infos
of a group of ``m`` robots into a *schema* (each leaf's path, dtype and trailing shape; a worker
sends it only when it changes), one 2-D block per dtype (a row per leaf column, a column per
robot) and the object-dtype leaves. :class:`InfoMerger` joins the blocks of the workers'
consecutive robot groups and rebuilds the infos that
:func:`~lipgym.envs.vector_infos.merge_infos` gives for the same groups: the same keys in the
same order, dtypes, shapes and values (tested).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["InfoMerger", "pack_infos", "unpack_infos"]

#: one leaf of a schema: (path of keys, dtype, trailing shape)
Leaf = tuple[tuple[str, ...], np.dtype, tuple[int, ...]]
Packed = tuple[tuple[Leaf, ...], tuple[NDArray, ...], tuple[NDArray, ...]]

_ROW, _COLUMNS, _OBJECT, _NO_MASK, _DICT = range(5)


def _leaves(infos: dict[str, Any], path: tuple[str, ...], out: list, m: int) -> bool:
    """Append the ``(path, array)`` leaves of ``infos`` to ``out`` depth first; False where a
    value is neither a dict nor an array with ``m`` rows (or a dict is empty)."""
    if not infos:
        return False
    for key, value in infos.items():
        if type(value) is dict:
            if not _leaves(value, (*path, key), out, m):
                return False
        elif isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == m:
            out.append(((*path, key), value))
        else:
            return False
    return True


def pack_infos(infos: dict[str, Any], m: int) -> Packed | None:
    """``(schema, blocks, objects)`` of the vector infos of ``m`` robots, or None where they
    are not all arrays of ``m`` rows in dicts (send those as they are).

    ``blocks``: per numeric dtype, in the order of its first leaf, a (columns, m) array holding
    each leaf's columns in schema order; ``objects``: the object-dtype leaves in schema order.
    """
    leaves: list[tuple[tuple[str, ...], NDArray]] = []
    if not _leaves(infos, (), leaves, m):
        return None
    schema = tuple((path, v.dtype, v.shape[1:]) for path, v in leaves)
    rows: dict[np.dtype, list[NDArray]] = {}
    objects = []
    for _, v in leaves:
        if v.dtype == object:
            objects.append(v)
        else:
            rows.setdefault(v.dtype, []).append(v.reshape(m, -1).T)
    return schema, tuple(np.concatenate(r) for r in rows.values()), tuple(objects)


def _plan(schema: tuple[Leaf, ...]) -> list:
    """How to rebuild the infos of ``schema`` in :func:`merge_infos`' order: at each level the
    leaves in order, then the nested dicts, then a False mask for each key without one."""
    blocks: dict[np.dtype, int] = {}
    offsets: list[int] = []
    specs = []
    n_obj = 0
    for path, dtype, shape in schema:
        if dtype == np.dtype(object):
            specs.append((path, (_OBJECT, n_obj)))
            n_obj += 1
            continue
        b = blocks.setdefault(dtype, len(blocks))
        if b == len(offsets):
            offsets.append(0)
        width = int(np.prod(shape, dtype=np.int64))
        a = offsets[b]
        offsets[b] += width
        spec = (_ROW, b, a) if shape == () else (_COLUMNS, b, a, width, shape)
        specs.append((path, spec))

    def level(items: list) -> list:
        flat, nested = [], {}
        keys = dict.fromkeys(path[0] for path, _ in items)  # the group's own key order
        for path, spec in items:
            if len(path) == 1:
                flat.append((path[0], spec))
            else:
                nested.setdefault(path[0], []).append((path[1:], spec))
        out = flat + [(key, (_DICT, level(sub))) for key, sub in nested.items()]
        out += [
            (f"_{key}", (_NO_MASK,))
            for key in keys
            if not key.startswith("_") and f"_{key}" not in keys
        ]
        return out

    return level(specs)


def _rebuild(plan: list, blocks: list[NDArray], objects: list[NDArray], n: int) -> dict:
    out: dict[str, Any] = {}
    for key, spec in plan:
        kind = spec[0]
        if kind == _ROW:
            out[key] = blocks[spec[1]][spec[2]]
        elif kind == _COLUMNS:
            _, b, a, width, shape = spec
            out[key] = np.ascontiguousarray(blocks[b][a : a + width].T).reshape((n, *shape))
        elif kind == _OBJECT:
            out[key] = objects[spec[1]]
        elif kind == _NO_MASK:
            out[key] = np.zeros(n, dtype=bool)
        else:
            out[key] = _rebuild(spec[1], blocks, objects, n)
    return out


def unpack_infos(packed: Packed, m: int) -> dict[str, Any]:
    """The infos of one packed group of ``m`` robots (in :func:`merge_infos`' key order)."""
    schema, blocks, objects = packed
    return _rebuild(_plan(schema), list(blocks), list(objects), m)


class InfoMerger:
    """Merges the packed infos of ``len(sizes)`` consecutive robot groups (``sizes`` robots
    each), remembering each group's last schema (a group sends None for an unchanged one)."""

    def __init__(self, sizes: list[int]) -> None:
        self.sizes = list(sizes)
        self.n = sum(self.sizes)
        self._schemas: list[tuple[Leaf, ...] | None] = [None] * len(self.sizes)
        self._plan: list | None = None  # of the schema every group shares; None: they differ
        self._dirty = False

    def note(self, k: int, schema: tuple[Leaf, ...]) -> None:
        """Remember group ``k``'s new ``schema`` (call it for every reply that carries one, even
        one a failed step discards: the group sends None from then on)."""
        if schema != self._schemas[k]:
            self._schemas[k], self._dirty = schema, True

    def packs(self, parts: list[tuple], groups: list[int] | None = None) -> list[Packed]:
        """The ``(schema or None, blocks, objects)`` of the groups ``groups`` (default: all, in
        order) with each schema filled in from the group's last one."""
        out = []
        for k, (schema, blocks, objects) in zip(
            range(len(parts)) if groups is None else groups, parts, strict=True
        ):
            if schema is None:
                schema = self._schemas[k]
                if schema is None:
                    raise RuntimeError(f"worker {k} sent packed infos before their schema")
            else:
                self.note(k, schema)
            out.append((schema, blocks, objects))
        if self._dirty:
            first = self._schemas[0]
            same = first is not None and all(s == first for s in self._schemas[1:])
            self._plan = _plan(first) if same else None  # type: ignore[arg-type]
            self._dirty = False
        return out

    def merge(self, packs: list[Packed]) -> dict[str, Any] | None:
        """The merged infos of ``packs`` (from :meth:`packs`), or None where the groups'
        schemas differ (merge their :func:`unpack_infos` instead)."""
        if self._plan is None:
            return None
        blocks = [np.concatenate([p[1][b] for p in packs], axis=1) for b in range(len(packs[0][1]))]
        objects = [np.concatenate([p[2][i] for p in packs]) for i in range(len(packs[0][2]))]
        return _rebuild(self._plan, blocks, objects, self.n)
