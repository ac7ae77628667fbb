"""The selection rule applied to validation reports (agents.tools.selection)."""

import json

import pytest

from agents.tools.selection import main, select

WALK = ("flat", "speed-0.1", "speed-0.2", "speed-0.3")
MISMATCH = ("mismatch-torso+20%", "mismatch-kp-20%")


def _agent(name, surv=1.0, vel=0.05, mismatch=(0.9, 0.5), j50=(10.0, 6.0)):
    rows = [
        {"agent": name, "scenario": sc, "survival_rate": surv, "vel_rms_mps": vel} for sc in WALK
    ]
    rows += [
        {"agent": name, "scenario": sc, "survival_rate": s, "vel_rms_mps": vel}
        for sc, s in zip(MISMATCH, mismatch, strict=True)
    ]
    rows += [
        {
            "agent": name,
            "scenario": sc,
            "survival_rate": 0.5,
            "vel_rms_mps": vel,
            "push_impulse_50_Ns": j,
        }
        for sc, j in zip(("push-sagittal", "push-lateral"), j50, strict=True)
    ]
    return rows


def _report(*agents):
    return {"results": [r for a in agents for r in a]}


def test_pick_is_the_eligible_candidate_with_the_largest_smaller_push_ratio():
    base = _agent("plan-only", mismatch=(0.6, 0.1), j50=(10.0, 5.0))
    # a: eligible, ratios 2.0 / 1.2 -> 1.2; b: eligible, 1.5 / 1.5 -> 1.5; c: pushes most, not
    # eligible (velocity error 10 % above plan-only's)
    a = _agent("a", mismatch=(0.8, 0.3), j50=(20.0, 6.0))
    b = _agent("b", mismatch=(1.0, 0.3), j50=(15.0, 7.5))
    c = _agent("c", vel=0.055, mismatch=(1.0, 0.3), j50=(30.0, 15.0))
    helper = _agent("plan-only+step-adjust", j50=(40.0, 40.0))
    pick, cands = select(_report(base, helper, a, b, c))
    assert [x.name for x in cands] == ["a", "b", "c"]  # baselines are not candidates
    assert [x.eligible for x in cands] == [True, True, False]
    assert not cands[2].clauses["flat velocity"]
    assert pick.name == "b"


def test_mismatch_clause_is_capped_at_full_survival_and_fallback_counts_clauses():
    base = _agent("plan-only", mismatch=(0.9, 0.1))
    # plan-only at 90 %: 100 % meets it (+20 pp capped at 100 %), 95 % does not
    full = _agent("full", surv=0.9, mismatch=(1.0, 0.3))
    short = _agent("short", surv=0.9, mismatch=(0.95, 0.3))
    pick, cands = select(_report(base, full, short))
    assert cands[0].clauses["mismatch-torso+20%"] and not cands[1].clauses["mismatch-torso+20%"]
    assert not any(c.eligible for c in cands)  # both fall on flat and at every speed
    assert pick.name == "full"  # most clauses met
    # a tie goes to the later candidate
    pick, _ = select(_report(base, full, _agent("full-later", surv=0.9, mismatch=(1.0, 0.3))))
    assert pick.name == "full-later"


def test_bad_reports_name_what_is_missing(tmp_path, capsys):
    with pytest.raises(ValueError, match="plan-only"):
        select(_report(_agent("a")))
    with pytest.raises(ValueError, match="no candidate"):
        select(_report(_agent("plan-only")))
    flat_only = [r for r in _agent("plan-only") + _agent("a") if r["scenario"] != "speed-0.2"]
    with pytest.raises(KeyError, match=r"speed-0\.2"):
        select({"results": flat_only})
    path = tmp_path / "v.json"
    path.write_text(
        json.dumps(_report(_agent("plan-only"), _agent("a", mismatch=(1.0, 0.7), j50=(12.0, 6.0))))
    )
    main([str(path)])
    out = capsys.readouterr().out
    assert "pick: a (eligible" in out and "sagittal 1.20" in out


def test_a_j50_above_the_sweep_counts_as_its_lower_bound():
    from agents.tools.selection import push_ratios

    base = {
        "push-sagittal": {"push_impulse_50_Ns": 10.0},
        "push-lateral": {"push_impulse_50_Ns": 5.0},
    }
    above = {
        "push-sagittal": {"push_impulse_50_Ns": 15.0},
        "push-lateral": {"push_impulse_50_Ns": None, "push_impulse_50_bounds_Ns": [20.0, None]},
    }
    below = {
        "push-sagittal": {"push_impulse_50_Ns": 15.0},
        "push-lateral": {"push_impulse_50_Ns": None, "push_impulse_50_bounds_Ns": [0.0, 2.0]},
    }
    assert push_ratios(above, base) == pytest.approx((1.5, 4.0))
    assert push_ratios(below, base) == pytest.approx((1.5, 0.0))
