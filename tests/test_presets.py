"""Controller presets: one config value names the controller; each has its registered ids."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import pytest

from lipgym.control import (
    CONTROLLER_PRESETS,
    DEFAULT_PRESET,
    ControllerConfig,
    controller_preset,
    preset_name,
)
from lipgym.envs import ENV_IDS, PRESET_ENV_IDS, WalkEnvConfig, env_id_for, make_config
from lipgym.errors import ConfigError

DCM4 = {
    "controller.step_adjust.enabled": True,
    "controller.step_adjust.step_timing": True,
    "controller.step_adjust.timing_lateral": False,
    "controller.stabilizer.dcm_gain": 4.0,
}


def test_a_preset_is_its_dotted_options():
    assert make_config(None, controller="step-timing-dcm4") == make_config(
        None, controller="classic", **DCM4
    )
    # without a preset, dotted options apply on top of the registered one
    assert make_config(None, **DCM4).controller.recovery.enabled is True
    assert make_config(None, controller="classic").controller == ControllerConfig()
    assert WalkEnvConfig(controller="step-adjust").controller.step_adjust.enabled is True
    # dotted options apply on top of the preset, whatever the order they are given in
    cfg = make_config(None, **{"controller.stabilizer.dcm_gain": 5.0, "controller": "step-timing"})
    assert cfg.controller.stabilizer.dcm_gain == 5.0 and cfg.controller.step_adjust.step_timing


def test_preset_names_round_trip_and_unknown_ones_are_rejected():
    for name, config in CONTROLLER_PRESETS.items():
        assert preset_name(config) == name
        as_json = dataclasses.asdict(config)  # as config.json stores it
        assert preset_name(as_json) == name
    custom = make_config(None, **{"controller.stabilizer.dcm_gain": 3.5}).controller
    assert preset_name(custom) is None
    with pytest.raises(ConfigError, match="controller preset must be one of"):
        controller_preset("fastest")
    with pytest.raises(ConfigError, match="preset must be one of"):
        env_id_for("fastest")


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_preset_has_its_registered_ids(env_id):
    preset, push = PRESET_ENV_IDS[env_id]
    env = gym.make(env_id)
    try:
        cfg = env.unwrapped.config
        assert cfg.controller == CONTROLLER_PRESETS[preset]
        assert cfg.perturbation.push is push
        assert env_id_for(preset, push) == env_id
    finally:
        env.close()
    assert {p for p, _ in PRESET_ENV_IDS.values()} == set(CONTROLLER_PRESETS)


def test_the_registered_ids_walk_on_the_default_preset():
    for env_id in ("lipgym/G1Walk-v0", "lipgym/G1WalkPush-v0"):
        assert PRESET_ENV_IDS[env_id][0] == DEFAULT_PRESET == "cadence"
    # the controller config's own defaults are the classic preset, which keeps its own ids
    assert CONTROLLER_PRESETS["classic"] == ControllerConfig()
    assert env_id_for("classic") == "lipgym/G1WalkClassic-v0"
    assert env_id_for(DEFAULT_PRESET, push=True) == "lipgym/G1WalkPush-v0"


def test_a_stored_config_without_a_newer_field_counts_it_as_default():
    stored = dataclasses.asdict(CONTROLLER_PRESETS["step-adjust"])
    del stored["step_adjust"]["step_timing"], stored["step_adjust"]["timing_lateral"]
    assert preset_name(stored) == "step-adjust"
    stored["step_adjust"]["enabled"] = False
    assert preset_name(stored) == "classic"


def test_the_shipped_checkpoints_name_their_preset():
    """Each checkpoint's config.json names the controller it was trained on (as train.py writes
    it), and that name is what its controller config is."""
    import json
    from pathlib import Path

    root = Path(__file__).resolve().parents[1] / "checkpoints"
    configs = sorted(root.rglob("config.json"))
    assert configs
    # a run trained while the classic controller was the registered one names it "registered"
    legacy = {"registered": "classic"}
    for path in configs:
        cfg = json.loads(path.read_text())
        stored = legacy.get(cfg["controller_preset"], cfg["controller_preset"])
        assert stored == preset_name(cfg["env_config"]["controller"]), path
    shipped = json.loads((root / "residual-ppo-dcm4" / "config.json").read_text())
    assert shipped["controller_preset"] == "step-timing-dcm4"


@pytest.mark.parametrize("algo", ["ppo", "sac", "ppo_kl"])
def test_every_registered_id_has_hyperparameters(algo):
    """train.py (and rl-zoo3) find an entry for every registered id in each YAML."""
    from agents.training.hyperparams import load_hyperparams

    for env_id in PRESET_ENV_IDS:
        assert load_hyperparams(algo, env_id)["n_timesteps"] > 0
