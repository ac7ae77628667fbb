"""agents.evaluation.compare: each checkpoint against plan-only with the benchmark's targets."""

from __future__ import annotations

from agents.evaluation.compare import markdown_comparison, vs_plan_only


def _r(agent, scenario, **kw):
    base = {"survival_rate": 1.0, "vel_rms_mps": 0.05, "push_impulse_50_Ns": None, "episodes": 20}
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
            _r("res", "mismatch-kp-20%", survival_rate=0.65),  # +15 points
            _r("plan-only", "mismatch-friction-0.4", survival_rate=0.5),
            _r("res", "mismatch-friction-0.4", survival_rate=0.7),  # +20 points
            _r("plan-only", "rough"),
            _r("res", "rough"),
        ]
    }
    rows = {(r["scenario"], r["metric"]): r for r in vs_plan_only(report)}
    assert rows[("flat", "survival_rate")]["met"] is True
    assert rows[("flat", "vel_rms_mps")]["met"] is False
    assert rows[("push-sagittal", "push_impulse_50_Ns")]["met"] is True
    assert rows[("push-lateral", "push_impulse_50_Ns")]["met"] is None
    # the mismatch target is pooled over the suite (+17.5 points here: missed); the scenarios
    # are reported beside it without a target of their own
    assert rows[("mismatch-kp-20%", "survival_rate")]["met"] is None
    assert rows[("mismatch-friction-0.4", "survival_rate")]["met"] is None
    pooled = rows[("mismatch (pooled)", "survival_rate")]
    assert pooled["met"] is False and pooled["value"] == 0.675 and pooled["plan_only"] == 0.5
    assert pooled["value_text"].startswith("68 % [")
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


def test_the_pooled_mismatch_target_is_met_at_plus_20_points():
    report = {
        "results": [
            _r("plan-only", "mismatch-kp-20%", survival_rate=0.1),
            _r("res", "mismatch-kp-20%", survival_rate=0.3),
            _r("plan-only", "mismatch-friction-0.4", survival_rate=0.85),
            _r("res", "mismatch-friction-0.4", survival_rate=1.0),  # +15: no cap needed pooled
            _r("plan-only", "mismatch-torso+20%", survival_rate=0.6),
            _r("res", "mismatch-torso+20%", survival_rate=0.85),
        ]
    }
    (pooled,) = [r for r in vs_plan_only(report) if r["scenario"] == "mismatch (pooled)"]
    assert pooled["met"] is True  # 51.7 % -> 71.7 %: +20 points


def test_walking_differences_inside_the_noise_are_marked():
    """Paired per-episode data: a one-episode difference in 20 is within the noise, a large
    velocity error difference is measurable."""
    import numpy as np

    rng = np.random.default_rng(0)
    n = 20
    per = {"index": list(range(n)), "survived": [1] * n, "n_vel": [100] * n}
    vel = rng.uniform(0.2, 0.3, n)
    plan = {**_r("plan-only", "flat"), "per_episode": {**per, "vel_sq": list(vel)}}
    res = _r("res", "flat", survival_rate=0.95)
    res["per_episode"] = {**per, "survived": [0] + [1] * (n - 1), "vel_sq": list(4 * vel)}
    rows = {r["metric"]: r for r in vs_plan_only({"results": [plan, res]})}
    assert rows["survival_rate"]["noise"] == "within noise"
    assert rows["vel_rms_mps"]["noise"] == "measurable"


def _push_report(name, outcome, angles, seed=0):
    row = {
        "agent": name,
        "scenario": "push",
        "push_levels_Ns": [2.0 * (i + 1) for i in range(len(outcome))],
        "push_outcome": outcome,
        "push_angles": angles,
    }
    return {"results": [row], "seed": seed, "push_episodes": len(angles), "push_speed_mps": 0.25}


def test_two_reports_of_the_same_draws_compare_paired():
    import numpy as np
    import pytest

    from agents.evaluation.compare import paired_across

    rng = np.random.default_rng(0)
    angles = list(rng.uniform(-3, 3, 24))
    levels = np.arange(1, 13)[:, None]
    weak = (levels * 2 < rng.uniform(6, 10, 24)[None, :]).astype(int).tolist()
    strong = (levels * 2 < rng.uniform(14, 18, 24)[None, :]).astype(int).tolist()
    a, b = _push_report("strong", strong, angles), _push_report("weak", weak, angles)
    row = paired_across((a, "strong"), (b, "weak"))
    assert row["verdict"] == "better" and row["difference_ci"][0] > 0
    with pytest.raises(ValueError, match="push directions differ"):
        paired_across((a, "strong"), (_push_report("weak", weak, angles[::-1]), "weak"))
    with pytest.raises(ValueError, match="seed differ"):
        paired_across((a, "strong"), (_push_report("weak", weak, angles, seed=1), "weak"))
    with pytest.raises(ValueError, match="no push benchmark result of agent 'other'"):
        paired_across((a, "other"), (b, "weak"))


def test_report_cli_pairs_two_reports(tmp_path, capsys):
    import json

    import numpy as np

    from agents.evaluation.report import main

    angles = list(np.linspace(-3, 3, 8))
    outcome = [[1] * 8, [1] * 4 + [0] * 4, [0] * 8, [0] * 8]
    for name in ("a", "b"):
        (tmp_path / f"{name}.json").write_text(json.dumps(_push_report(name, outcome, angles)))
    main([str(tmp_path / "a.json"), "--pair", "a", str(tmp_path / "b.json"), "b"])
    out = capsys.readouterr().out
    assert "a vs b (push): J50 difference +0 N·s" in out and "no measurable difference" in out
