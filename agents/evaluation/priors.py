"""What a checkpoint acts through and on: its control interface and its controller (the prior).

A residual is evaluated through the interface it was trained with (:data:`INTERFACE_FIELDS`:
``prior``, ``action`` and their scales) and on the controller it was trained on top of
(:data:`PRIOR_FIELDS`: every controller option away from its default, the step adjustment's
``enabled`` always), both read from its training config. Beside ``plan-only`` (the registered
controller) a baseline runs on each other controller the checkpoints act on, named by its
preset: ``plan-only(step-timing-dcm4)`` (:mod:`lipgym.control.presets`), or by the options it
sets where it matches no preset.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from agents.evaluation.specs import PLAN_ONLY, AgentSpec
from lipgym.control import ControllerConfig, preset_name
from lipgym.envs import make_config

__all__ = [
    "INTERFACE_FIELDS",
    "PRIOR_FIELDS",
    "STEP_ADJUST",
    "agent_interface",
    "baseline_agents",
    "baseline_name",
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
#: stabilizer gains, step adjustment and step timing, ...; only those away from their defaults
#: are carried, but the step adjustment's ``enabled`` always)
_PRIOR_DEFAULTS = _leaf_defaults(ControllerConfig, _CONTROLLER_PREFIX)
PRIOR_FIELDS = tuple(_PRIOR_DEFAULTS)


def _at_path(config: dict[str, Any], path: str) -> tuple[bool, Any]:
    node: Any = config
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False, None
        node = node[part]
    return True, node


def interface_of(env_config: dict[str, Any] | None) -> dict[str, Any]:
    """The :data:`INTERFACE_FIELDS` and :data:`PRIOR_FIELDS` (by dotted path) of a training env
    config ({} for none: plan-only as registered)."""
    cfg = env_config or {}
    out = {k: cfg[k] for k in INTERFACE_FIELDS if k in cfg}
    for path in PRIOR_FIELDS:
        found, value = _at_path(cfg, path)
        if found and (path == STEP_ADJUST or value != _PRIOR_DEFAULTS[path]):
            out[path] = value
    return out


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
    return bool(interface.get(STEP_ADJUST, False))


def _nested(dotted: dict[str, Any]) -> dict[str, Any]:
    """``{"a.b.c": v}`` → ``{"a": {"b": {"c": v}}}``."""
    out: dict[str, Any] = {}
    for key, value in dotted.items():
        node = out
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return out


def baseline_name(prior: dict[str, Any], preset: str | None) -> str:
    """``plan-only(<preset>)`` for the controller of the dotted options ``prior`` (its preset
    ``preset``); where it matches no preset, ``plan-only(<option>=<value>,...)`` with the
    options of ``prior`` (``controller.`` dropped)."""
    name = preset
    if name is None:
        name = ",".join(f"{k.removeprefix(_CONTROLLER_PREFIX)}={v}" for k, v in prior.items())
    return f"{PLAN_ONLY.name}({name})"


def baseline_agents(
    interfaces: list[dict[str, Any]],
    shared: dict[str, Any] | None = None,
    own_controller: bool | None = None,
) -> list[AgentSpec]:
    """The baselines to run beside checkpoints acting through ``interfaces`` (each with the
    ``shared`` env options every agent gets already applied): :data:`PLAN_ONLY`, and if
    ``own_controller``, plan-only on each distinct controller the checkpoints act on beyond
    what ``shared`` sets for every agent (their prior, :data:`PRIOR_FIELDS`: e.g. the step
    adjustment and its timing, a stabilizer gain), on the ``step-adjust`` preset if none does.
    None: when a checkpoint acts on such a controller."""
    shared = shared or {}
    priors: list[dict[str, Any]] = []
    for interface in interfaces:
        mine = {  # in PRIOR_FIELDS order: one name per controller, however it was spelled
            k: interface[k]
            for k in PRIOR_FIELDS
            if k in interface and interface[k] != shared.get(k, _PRIOR_DEFAULTS[k])
        }
        if mine and mine not in priors:
            priors.append(mine)
    if own_controller is None:
        own_controller = bool(priors)
    if not own_controller:
        return [PLAN_ONLY]
    out = [PLAN_ONLY]
    for prior in priors or [{STEP_ADJUST: True}]:
        preset = preset_name(make_config(None, **{**shared, **prior}).controller)
        out.append(
            AgentSpec(baseline_name(prior, preset), env_config=_nested(prior), preset=preset)
        )
    return out
