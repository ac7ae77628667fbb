"""What a checkpoint acts through and on: its control interface and its controller (the prior).

A residual is evaluated through the interface it was trained with (:data:`INTERFACE_FIELDS`:
``prior``, ``action`` and their scales) and on the controller it was trained on top of, both
read from its training config: the controller as ``controller`` (its preset, or ``classic``, the
controller config's own defaults) and, by dotted path (:data:`PRIOR_FIELDS`), each option away
from that preset. Beside ``plan-only`` (the registered controller,
:data:`lipgym.control.DEFAULT_PRESET`) a baseline runs on each other controller the
checkpoints act on, named by its preset: ``plan-only(classic)``,
``plan-only(step-timing-dcm4)`` (:mod:`lipgym.control.presets`), or by the options it sets
where it matches no preset.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import gymnasium as gym

from agents.evaluation.scenarios import EVAL_ENV
from agents.evaluation.specs import PLAN_ONLY, AgentSpec
from lipgym.control import CLASSIC_PRESET, ControllerConfig, controller_preset, preset_name
from lipgym.envs import WalkEnvConfig, make_config

__all__ = [
    "INTERFACE_FIELDS",
    "PRIOR_FIELDS",
    "STEP_ADJUST",
    "agent_interface",
    "baseline_agents",
    "baseline_name",
    "config_of",
    "controller_of",
    "interface_of",
    "uses_step_adjust",
    "with_shared",
]

#: the control-interface options a checkpoint is evaluated with, taken from its training config
#: (a scratch policy trained with ``prior="none"`` must act through that prior), unless
#: ``--env-kwargs`` sets them
INTERFACE_FIELDS = (
    "prior",
    "action",
    "residual_scale",
    "none_action_scale",
    "plan_zmp_scale",
    "plan_step_scale",
)

#: the option that turns the controller's online step adjustment on (a dotted env option)
STEP_ADJUST = "controller.step_adjust.enabled"
_CONTROLLER_PREFIX = "controller."


def _leaf_defaults(cls: type, prefix: str) -> dict[str, Any]:
    """``{dotted path: default}`` of every leaf field of a (nested) config dataclass."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        value = getattr(cls(), f.name)
        if dataclasses.is_dataclass(value):
            out.update(_leaf_defaults(type(value), f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = value
    return out


#: the controller options that are part of a checkpoint's prior (dotted paths into the env
#: config): the residual was trained on top of the controller with these settings (its gait,
#: stabilizer gains, step adjustment and step timing, recovery stepping, ...); an interface
#: carries those away from its ``controller`` preset
PRIOR_FIELDS = tuple(_leaf_defaults(ControllerConfig, _CONTROLLER_PREFIX))


def _json(value: Any) -> Any:
    return json.loads(json.dumps(value))  # tuples as lists: a stored config's form


def _at_path(config: dict[str, Any], path: str) -> tuple[bool, Any]:
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False, None
        node = node[part]
    return True, node


def interface_of(env_config: dict[str, Any] | None) -> dict[str, Any]:
    """The :data:`INTERFACE_FIELDS`, the ``controller`` preset and the :data:`PRIOR_FIELDS`
    away from it (by dotted path) of a training env config ({} for none: plan-only, on the
    evaluation env's controller). A stored controller matching no preset is ``classic`` and
    its options away from it; a field it lacks reads as the controller config's default."""
    cfg = env_config or {}
    out = {k: cfg[k] for k in INTERFACE_FIELDS if k in cfg}
    if "controller" not in cfg:
        return out
    preset = preset_name(cfg["controller"]) or CLASSIC_PRESET
    out["controller"] = preset
    base = _json(dataclasses.asdict(controller_preset(preset)))
    for path in PRIOR_FIELDS:
        found, value = _at_path(cfg, path)
        _, default = _at_path({"controller": base}, path)
        if found and _json(value) != default:
            out[path] = value
    return out


def config_of(interface: dict[str, Any], env_id: str = EVAL_ENV) -> WalkEnvConfig:
    """The env config an agent acting through ``interface`` (with any shared options already on
    it) walks in on ``env_id``, before a scenario's overrides: the id's registered kwargs, then
    the interface (its controller, unless it names none)."""
    return make_config(None, **{**(gym.spec(env_id).kwargs or {}), **interface})


def controller_of(interface: dict[str, Any]) -> ControllerConfig:
    """The controller an agent acting through ``interface`` walks on in the evaluation env
    (:data:`~agents.evaluation.scenarios.EVAL_ENV`: its registered preset unless the interface
    names one)."""
    return config_of(interface).controller


def agent_interface(agent: AgentSpec | None) -> dict[str, Any]:
    """The control interface ``agent`` acts through ({} for plan-only)."""
    return interface_of(agent.env_config if agent is not None else None)


def with_shared(interface: dict[str, Any], shared: dict[str, Any] | None) -> dict[str, Any]:
    """An agent's control ``interface`` with the ``shared`` env options (every agent's) on top;
    a preset given as ``controller`` in ``shared`` replaces the agent's own controller options
    (it sets the whole controller)."""
    shared = shared or {}
    if "controller" in shared:
        interface = {k: v for k, v in interface.items() if not k.startswith(_CONTROLLER_PREFIX)}
    return {**interface, **shared}


def uses_step_adjust(interface: dict[str, Any]) -> bool:
    """Whether an agent with this control interface walks with the controller's step adjustment."""
    return controller_of(interface).step_adjust.enabled


def baseline_name(interface: dict[str, Any], preset: str | None) -> str:
    """``plan-only(<preset>)`` for the controller of ``interface`` (its preset ``preset``);
    where it matches no preset, ``plan-only(<option>=<value>,...)`` with the options it sets
    away from the ``classic`` controller (``controller.`` dropped)."""
    name = preset
    if name is None:
        name = ",".join(
            f"{k.removeprefix(_CONTROLLER_PREFIX)}={v}"
            for k, v in interface.items()
            if k.startswith(_CONTROLLER_PREFIX)
        )
    return f"{PLAN_ONLY.name}({name})"


def baseline_agents(
    interfaces: list[dict[str, Any]],
    shared: dict[str, Any] | None = None,
    own_controller: bool | None = None,
) -> list[AgentSpec]:
    """The baselines to run beside checkpoints acting through ``interfaces`` (each with the
    ``shared`` env options every agent gets already applied): :data:`PLAN_ONLY` (on the
    evaluation env's controller with ``shared`` on top), and if ``own_controller``, plan-only
    on each distinct other controller the checkpoints act on (on the ``step-adjust`` preset if
    none does). None: when a checkpoint acts on another controller."""
    shared = shared or {}
    plan = controller_of(shared)
    others: list[ControllerConfig] = []
    for interface in interfaces:
        mine = controller_of(interface)
        if mine != plan and mine not in others:
            others.append(mine)
    if own_controller is None:
        own_controller = bool(others)
    out = [dataclasses.replace(PLAN_ONLY, preset=preset_name(plan))]  # the preset it runs
    if not own_controller:
        return out
    for controller in others or [controller_preset("step-adjust")]:
        env_config = {"controller": _json(dataclasses.asdict(controller))}
        preset = preset_name(controller)
        name = baseline_name(interface_of(env_config), preset)
        out.append(AgentSpec(name, env_config=env_config, preset=preset))
    return out
