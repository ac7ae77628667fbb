"""Loading a checkpoint never runs code from it: the pickle-free format, the trust rule for
pickle-based files, and the shipped checkpoints in that format."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from runtools import copy_run

from agents.evaluation import runner
from agents.training.checkpoints import load_model, load_vecnormalize
from agents.training.safe_checkpoint import (
    has_safe,
    load_safe,
    require_trusted,
    safe_paths,
    sign_run,
    written_here,
)
from lipgym.errors import CheckpointError

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow  # the shared training run


class _Payload:
    """A pickle whose loading writes a marker file (what a malicious checkpoint would do)."""

    def __init__(self, marker: Path) -> None:
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (self.marker, "the pickle ran"))


def _foreign(run: Path) -> Path:
    """The run as if another machine wrote it: no signature, no safe files."""
    cfg = json.loads((run / "config.json").read_text())
    cfg.pop("written_here", None)
    (run / "config.json").write_text(json.dumps(cfg))
    for stem in (run / "final_model", run / "best" / "best_model"):
        for path in safe_paths(stem):
            path.unlink(missing_ok=True)
    return run


def test_a_malicious_pickle_never_runs(trained_run, tmp_path):
    """A foreign checkpoint whose VecNormalize pickle carries a payload: evaluate.py (and the
    converter) refuse it with exit 2 and the way out, before any pickle is read."""
    run = _foreign(copy_run(trained_run, tmp_path / "downloaded"))
    marker = tmp_path / "marker.txt"
    (run / "final_model_vecnormalize.pkl").write_bytes(pickle.dumps(_Payload(marker)))
    for cmd in (
        ["evaluate.py", str(run), "--suite", "flat", "--episodes", "1"],
        ["-m", "agents.tools.convert", str(run)],
    ):
        out = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, cwd=ROOT)
        assert out.returncode == 2, out.stderr[-2000:]
        assert "pickle-based checkpoint" in out.stderr and "--trust-pickle" in out.stderr
        assert "Traceback" not in out.stderr
        assert not marker.exists()
    with pytest.raises(CheckpointError, match="did not write"):
        runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=5)
    assert not marker.exists()
    # with the flag the user takes the risk: here it runs (the point of refusing by default)
    with pytest.raises(CheckpointError):
        load_vecnormalize(run / "final_model.zip", None)
    assert marker.exists()


def test_the_safe_format_acts_as_the_sb3_policy_bit_for_bit(trained_run):
    import gymnasium as gym
    from stable_baselines3.common.vec_env import DummyVecEnv

    model = load_model(trained_run / "final_model.zip", "ppo", device="cpu")
    env = gym.make("lipgym/G1Walk-v0")
    vn = load_vecnormalize(trained_run / "final_model.zip", DummyVecEnv([lambda: env]))
    safe = load_safe(trained_run / "final_model.zip")
    assert safe.num_timesteps == model.num_timesteps == 2048
    obs = np.random.default_rng(0).normal(0.0, 2.0, (100, *model.observation_space.shape))
    obs = obs.astype(np.float32)
    for o in obs:
        np.testing.assert_array_equal(safe.normalize_obs(o), vn.normalize_obs(o))
        a_sb3, _ = model.predict(vn.normalize_obs(o), deterministic=True)
        a_safe, _ = safe.predict(safe.normalize_obs(o), deterministic=True)
        np.testing.assert_array_equal(a_safe, a_sb3)
    batch_sb3, _ = model.predict(vn.normalize_obs(obs), deterministic=True)
    batch_safe, _ = safe.predict(safe.normalize_obs(obs), deterministic=True)
    np.testing.assert_array_equal(batch_safe, batch_sb3)
    assert np.abs(batch_sb3).max() > 1e-3  # the policy acts: the check is not 0 == 0
    env.close()


def test_a_truncated_or_edited_weights_file_is_refused(trained_run, tmp_path):
    run = copy_run(trained_run, tmp_path / "edited")
    tensors, meta = safe_paths(run / "final_model.zip")
    data = tensors.read_bytes()
    tensors.write_bytes(data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="truncated or edited"):
        load_safe(tensors)
    flipped = bytearray(data)
    flipped[-10] ^= 0xFF
    tensors.write_bytes(bytes(flipped))
    with pytest.raises(CheckpointError, match="truncated or edited"):
        load_safe(tensors)
    tensors.write_bytes(data)
    desc = json.loads(meta.read_text())
    desc["policy_kwargs"]["activation_fn"] = "os.system"
    meta.write_text(json.dumps(desc))
    with pytest.raises(CheckpointError, match=r"activation 'os\.system' is not one of"):
        load_safe(tensors)
    meta.write_text("{not json")
    with pytest.raises(CheckpointError, match="cannot read"):
        load_safe(tensors)


def test_runs_written_here_are_signed(trained_run, tmp_path, monkeypatch):
    cfg = json.loads((trained_run / "config.json").read_text())
    assert written_here(cfg)
    require_trusted(trained_run / "final_model.zip", cfg, trust_pickle=False)  # no error
    forged = {**cfg, "written_here": "0" * 64}
    assert not written_here(forged) and not written_here({**cfg, "seed": cfg["seed"] + 1})
    with pytest.raises(CheckpointError, match="did not write"):
        require_trusted(trained_run / "final_model.zip", forged, trust_pickle=False)
    require_trusted(trained_run / "final_model.zip", forged, trust_pickle=True)
    monkeypatch.setenv("LIPGYM_KEY_FILE", str(tmp_path / "other_machine.key"))
    assert not written_here(cfg)  # another machine's key
    sign_run(cfg)
    assert written_here(cfg) and os.stat(tmp_path / "other_machine.key").st_mode & 0o077 == 0


def test_convert_writes_the_safe_files_of_a_trusted_run(trained_run, tmp_path):
    from agents.tools.convert import convert

    run = _foreign(copy_run(trained_run, tmp_path / "to-convert"))
    with pytest.raises(CheckpointError, match="did not write"):
        convert(run)
    written = convert(run, trust_pickle=True, drop_pickles=True)
    assert run / "final_model.safetensors" in written and has_safe(run / "final_model.zip")
    assert not (run / "final_model.zip").exists()
    report = runner.evaluate([run], suite="flat", episodes=1, max_episode_steps=20)
    assert [a["name"] for a in report["agents"]] == ["plan-only", "to-convert"]


def test_the_shipped_checkpoints_hold_no_pickle_and_evaluate_as_before():
    """The shipped checkpoints are in the safe format only, and evaluate as their SB3
    zips did (tests/data/shipped_reference.json, recorded from the zips before conversion)."""
    shipped = sorted((ROOT / "checkpoints").rglob("config.json"))
    assert shipped
    for cfg in shipped:
        names = {p.name for p in cfg.parent.iterdir()}
        assert "final_model.safetensors" in names, cfg.parent
        assert not any(n.endswith((".zip", ".pkl")) for n in names), cfg.parent
    ref = json.loads((ROOT / "tests" / "data" / "shipped_reference.json").read_text())
    report = runner.evaluate(
        [ROOT / "checkpoints" / "residual-ppo-dcm4", ROOT / "checkpoints/ablations/hybrid-timing"],
        suite="flat",
        episodes=2,
        max_episode_steps=150,
        workers=1,
    )
    got = [{k: r[k] for k in ref["results"][0]} for r in report["results"]]
    # the reference's plan-only walked on the classic controller, registered when it was
    # recorded; every other agent acts on the controller its config names, as then
    assert [r["agent"] for r in got] == [r["agent"] for r in ref["results"]]
    # exact on the machine that recorded it; elsewhere torch's CPU kernels may round the policy
    # differently in the last bit, and 150 steps carry that to ~1e-12 (a wrong load is ~1e-2)
    assert got[0]["agent"] == "plan-only"
    for g, r in zip(got[1:], ref["results"][1:], strict=True):
        assert (g["agent"], g["scenario"]) == (r["agent"], r["scenario"])
        numbers = {k: v for k, v in r.items() if k not in ("agent", "scenario")}
        assert {k: g[k] for k in numbers} == pytest.approx(numbers, rel=1e-9, abs=1e-12), g["agent"]


def test_a_save_cut_short_leaves_no_zip_without_its_companions(tmp_path, monkeypatch):
    # the zip is written last: a run killed while saving leaves the previous checkpoint the
    # newest one, never a zip whose VecNormalize is missing (what a resume would refuse)
    from agents.training import checkpoints

    class _Norm:
        def save(self, path):
            Path(path).write_bytes(b"norm")

    class _Model:
        def get_vec_normalize_env(self):
            return _Norm()

        def save(self, path):
            raise KeyboardInterrupt  # killed while writing the model

    written = []
    monkeypatch.setattr(checkpoints, "write_safe", lambda model, path: written.append(path))
    with pytest.raises(KeyboardInterrupt):
        checkpoints.save_checkpoint(_Model(), tmp_path / "step_128.zip")
    assert (tmp_path / "step_128_vecnormalize.pkl").read_bytes() == b"norm"
    assert written == [tmp_path / "step_128.zip"]  # the safe files before the zip too
    assert not (tmp_path / "step_128.zip").exists()
