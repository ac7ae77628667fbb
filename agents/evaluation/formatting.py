"""Table cells of an evaluation report: a value, a result's value with its interval."""

from __future__ import annotations

import math
from typing import Any

from agents.evaluation.metrics import j50_bounds
from agents.evaluation.push_report import format_ci

__all__ = ["format_result", "format_value"]


def format_value(v: Any, digits: int = 3) -> str:
    """A table cell: ``—`` for None, floats to ``digits`` significant digits."""
    if v is None:
        return "—"
    if isinstance(v, float):
        return f"{v:.{digits}g}" if abs(v) < 1000 else f"{v:.0f}"
    return str(v)


def format_result(result: dict[str, Any], key: str) -> str:
    """A result's cell: :func:`format_value`, except a J50 outside the push sweep, shown by its
    bound (``> 20`` where survival never fell below 50 % up to 20 N·s, ``< 2`` where it was below
    from the first level on)."""
    v = result.get(key)
    if key == "push_impulse_50_Ns" and v is None:
        b = j50_bounds(result)
        if b is not None:
            return f"> {b[0]:g}" if math.isinf(b[1]) else f"< {b[1]:g}"
    ci = result.get(_CI_KEYS.get(key, ""))
    if key == "survival_rate" and ci is not None:
        return f"{100 * v:.0f} % [{100 * ci[0]:.0f}, {100 * ci[1]:.0f}]"
    if ci is not None and v is not None:
        return f"{format_value(v)} {format_ci(ci)}"
    return format_value(v)


#: the CI beside a metric in a report's result (where the evaluation measured one)
_CI_KEYS = {
    "survival_rate": "survival_ci",
    "vel_rms_mps": "vel_rms_ci_mps",
    "com_rms_m": "com_rms_ci_m",
    "push_impulse_50_Ns": "push_impulse_50_ci_Ns",
}
