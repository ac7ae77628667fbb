"""agents.evaluation.compare: each checkpoint against plan-only with the benchmark's targets."""

from __future__ import annotations

from agents.evaluation.compare import markdown_comparison, vs_plan_only


def _r(agent, scenario, **kw):
    base = {"survival_rate": 1.0, "vel_rms_mps": 0.05, "push_impulse_50_Ns": None}
    return {"agent": agent, "scenario": scenario, **base, **kw}


def test_targets_per_suite():
    report = {
        "results": [
            _r("plan-only", "flat"),
            _r("res", "flat", vel_rms_mps=0.06),  # tracks worse: missed
            _r("plan-only", "push-sagittal", push_impulse_50_Ns=9.0),
            _r("res", "push-sagittal", push_impulse_50_Ns=18.0),  # exactly 2x: met
            _r("plan-only", "push-lateral", push_impulse_50_Ns=7.0),
            _r("res", "push-lateral", push_impulse_50_Ns=None),  # never reached 50 %
            _r("plan-only", "mismatch-kp-20%", survival_rate=0.5),
            _r("res", "mismatch-kp-20%", survival_rate=0.65),  # +15 points: missed
            _r("plan-only", "mismatch-friction-0.4", survival_rate=0.5),
            _r("res", "mismatch-friction-0.4", survival_rate=0.7),  # +20 points: met
            _r("plan-only", "rough"),
            _r("res", "rough"),
        ]
    }
    rows = {(r["scenario"], r["metric"]): r for r in vs_plan_only(report)}
    assert rows[("flat", "survival_rate")]["met"] is True
    assert rows[("flat", "vel_rms_mps")]["met"] is False
    assert rows[("push-sagittal", "push_impulse_50_Ns")]["met"] is True
    assert rows[("push-lateral", "push_impulse_50_Ns")]["met"] is None
    assert rows[("mismatch-kp-20%", "survival_rate")]["met"] is False
    assert rows[("mismatch-friction-0.4", "survival_rate")]["met"] is True
    assert rows[("rough", "survival_rate")]["met"] is None
    assert all(r["agent"] == "res" for r in rows.values())
    # J50 outside the sweep: its bounds decide where they can
    for bounds, met in (([20.0, None], True), ([10.0, None], None), ([0.0, 2.0], False)):
        rep = {
            "results": [
                _r("plan-only", "push-lateral", push_impulse_50_Ns=6.0),
                _r("res", "push-lateral", push_impulse_50_bounds_Ns=bounds),
            ]
        }
        (row,) = vs_plan_only(rep)
        assert row["met"] is met, bounds
        assert row["value_text"] == (f"> {bounds[0]:g}" if bounds[1] is None else "< 2")
    md = markdown_comparison(list(rows.values()))
    assert md.count("\n") == len(rows) + 1 and "**no**" in md


def test_markdown_results_rows():
    from agents.evaluation.compare import markdown_results

    report = {
        "results": [
            {**_r("plan-only", "flat"), "episodes": 20},
            {**_r("res", "flat"), "episodes": 20},
        ]
    }
    md = markdown_results(report).splitlines()
    assert len(md) == 4 and md[2].startswith("| flat | plan-only | 20 | 1 |")
