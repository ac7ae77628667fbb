"""Gymnasium's vector info layout for the batched vector envs: each key an array of N rows (an
object array for values that are not numbers) beside a boolean mask ``"_" + key`` of the robots
that have it, nested dicts alike.

:func:`put_rows` writes the values of some robots, :func:`select_rows` keeps some robots (the
``final_info`` of the robots whose episode ended) and :func:`merge_infos` joins the infos of
consecutive groups of robots (the worker processes').
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["merge_infos", "put_rows", "select_rows"]


def put_rows(infos: dict[str, Any], key: str, rows: list[int], values: Any, n: int) -> None:
    """Gymnasium's vector info layout: ``values`` (one per robot of ``rows``, sorted; a dict of
    such recursively) into ``infos[key]`` (N rows) and its mask ``infos["_" + key]``."""
    full = len(rows) == n  # every robot, in order
    if isinstance(values, dict):
        sub = infos.setdefault(key, {})
        for k, v in values.items():
            put_rows(sub, k, rows, v, n)
    else:
        arr = infos.get(key)
        if isinstance(values, list):
            if arr is None:
                arr = infos[key] = np.full(n, None, dtype=object)
            for i, v in zip(rows, values, strict=True):
                arr[i] = v
        else:
            values = np.asarray(values)
            if arr is None and full and values.shape[:1] == (n,):
                infos[key] = values.copy()
            else:
                if arr is None:
                    arr = np.zeros((n, *values.shape[1:]), dtype=values.dtype)
                    infos[key] = arr
                arr[slice(None) if full else rows] = values
    mask = infos.get(f"_{key}")
    if mask is None and full:
        infos[f"_{key}"] = np.ones(n, dtype=bool)
        return
    if mask is None:
        mask = infos[f"_{key}"] = np.zeros(n, dtype=bool)
    mask[slice(None) if full else rows] = True


def select_rows(infos: dict[str, Any], rows: NDArray[np.bool_]) -> dict[str, Any]:
    """A copy of vector ``infos`` holding only the robots of the boolean mask ``rows``."""
    out: dict[str, Any] = {}
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos[f"_{key}"] & rows
        if not mask.any():
            continue
        out[key] = select_rows(value, rows) if isinstance(value, dict) else value.copy()
        out[f"_{key}"] = mask
    return out


def merge_infos(parts: list[dict[str, Any]], starts: list[int], n: int) -> dict[str, Any]:
    """Gymnasium vector infos of consecutive groups of robots (group k's rows start at robot
    ``starts[k]``) as the infos of all ``n`` robots (arrays and ``_key`` masks, recursively)."""
    out: dict[str, Any] = {}
    nested = []
    for key in dict.fromkeys(k for part in parts for k in part):
        values = [part.get(key) for part in parts]
        if any(isinstance(v, dict) for v in values):
            nested.append(key)
            continue
        if (
            all(v is not None for v in values)
            and len({(v.dtype, v.shape[1:]) for v in values}) == 1
            and sum(len(v) for v in values) == n
        ):  # every group has it alike: one concatenation (the groups are in order)
            out[key] = np.concatenate(values)
            continue
        arr = None
        for value, start in zip(values, starts, strict=True):
            if value is None:
                continue
            if arr is None:
                arr = out[key] = (
                    np.full(n, None, dtype=object)
                    if value.dtype == object
                    else np.zeros((n, *value.shape[1:]), dtype=value.dtype)
                )
            arr[start : start + len(value)] = value
    for key in nested:
        out[key] = merge_infos([part.get(key, {}) for part in parts], starts, n)
    for part in parts:  # masks of keys a group lacks: False there
        for key in part:
            if not key.startswith("_"):
                out.setdefault(f"_{key}", np.zeros(n, dtype=bool))
    return out
