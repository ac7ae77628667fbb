"""Named controller presets: the analytical controller a policy acts on, as one config value.

``gym.make("lipgym/G1Walk-v0", controller="step-timing-dcm4")`` (or ``--env-kwargs
controller=step-timing-dcm4`` on the command line) gives that controller; dotted options such as
``controller.stabilizer.dcm_gain=5.0`` apply on top of the preset. Every preset has its own
registered env ids (:data:`lipgym.envs.ENV_IDS`); ``lipgym/G1Walk-v0`` and
``lipgym/G1WalkPush-v0`` walk on :data:`DEFAULT_PRESET` (``cadence``, the benchmark's
plan-only). :class:`ControllerConfig`'s own defaults are the ``classic`` preset: a stored config
without a field the controller has since gained reads as the controller it was written for.

=====================  ==================================================================
preset                 the controller
=====================  ==================================================================
``classic``            fixed footsteps and timing (0.8 s steps), DCM feedback gain 3: the
                       dataclass defaults, registered before ``quick-recovery``
``step-adjust``        the online capture-point step adjustment on
                       (``step_adjust.enabled``)
``step-timing``        ``step-adjust`` plus step timing along the heading (a step beyond its
                       limits lands sooner: ``step_adjust.step_timing``,
                       ``step_adjust.timing_lateral=False``)
``step-timing-dcm4``   ``step-timing`` with DCM feedback gain 4 (``stabilizer.dcm_gain``)
``recovery``           recovery stepping (:mod:`lipgym.control.recovery`: the next two
                       footsteps and their timing chosen every tick from the measured DCM),
                       DCM feedback gain 4; no step adjustment
``quick-recovery``     ``recovery`` on a quicker gait: 0.45 s single support, 0.04 s double
                       support (0.49 s steps, ``classic`` 0.8 s), re-timed single supports
                       down to 0.25 s: the next step always comes soon. Registered
                       before ``cross-over``
``cross-over``         ``quick-recovery`` whose recovery may also land the swinging foot in
                       line with or up to 3 cm across the stance foot, at least 0.2 m
                       ahead of or behind it (``recovery.cross_over``), the swing routed
                       around the stance leg (``gait.keep_out_length``). Registered
                       before ``sidestep``
``swing-zmp``          ``cross-over`` whose CoM plan compensates the swinging leg's share
                       of the ZMP (``gait.swing_zmp_gain`` 0.006 s²,
                       :mod:`lipgym.gait.swing_zmp`): walks 0.5 m/s
``stance-yaw``         ``swing-zmp`` whose whole-body IK takes half of a loaded foot's
                       measured yaw error as that foot's yaw target
                       (``stance_yaw_feedback`` 0.5), so a stance foot's yaw slip is
                       turned back onto the plan's heading
``sidestep``           ``stance-yaw`` with sidesteps up to 0.2 m per stride
                       (``gait.max_step_lateral``, 0.12 before: 0.2 m/s sideways on
                       0.49 s steps), the lateral speed and the turning rate of the
                       footsteps changing by at most 0.1 m/s and 0.2 rad/s per step
                       (``gait.max_lateral_change``, ``gait.max_turn_change``): plans
                       up to 0.71 m/s forward, 0.2 m/s sideways, 0.71 rad/s turning.
                       Registered before ``cadence``
``cadence``            ``sidestep`` with its step timing scheduled by the command
                       (:mod:`lipgym.gait.cadence`): above 0.8 m/s forward the steps
                       shorten as ``sqrt(0.8 / v)``, within ``gait.max_step_forward``
                       0.42 m (0.42 s, 0.42 m steps at 1 m/s), and a sideways or turning
                       command past a per-step limit gets shorter steps, down to 0.3 s
                       (``gait.min_step_duration``); above 0.6 m/s a fast gait
                       (``gait.fast_speed``): 5 cm swings (``gait.fast_swing_height``,
                       4 cm below), pelvis attitude gain 6
                       (``stabilizer.fast_attitude_gain``, 3 below) and the recovery's
                       reach at least the commanded step plus 0.1 m
                       (``recovery.fast_reach_margin``): walks 0.7 m/s. Every command
                       ``sidestep`` plans at up to 0.6 m/s, it walks as ``sidestep``
                       does, bit for bit.
                       Plans every command of :data:`lipgym.envs.command.COMMAND_LIMITS`.
                       Registered (:data:`DEFAULT_PRESET`)
=====================  ==================================================================
"""

from __future__ import annotations

import dataclasses
from typing import Any

from lipgym.control.controller_config import ControllerConfig
from lipgym.control.recovery import RecoveryConfig
from lipgym.control.stabilizer_config import StabilizerConfig
from lipgym.control.step_adjust import StepAdjustConfig
from lipgym.errors import ConfigError
from lipgym.gait import GaitConfig

__all__ = [
    "CLASSIC_PRESET",
    "CONTROLLER_PRESETS",
    "DEFAULT_PRESET",
    "controller_preset",
    "preset_name",
]

#: the preset of the registered env ids (``lipgym/G1Walk-v0``): the benchmark's plan-only
DEFAULT_PRESET = "cadence"
#: the preset that is :class:`ControllerConfig`'s own defaults (a stored config's base)
CLASSIC_PRESET = "classic"

_STEP_ADJUST = StepAdjustConfig(enabled=True)
_STEP_TIMING = dataclasses.replace(_STEP_ADJUST, step_timing=True, timing_lateral=False)
_QUICK_RECOVERY = ControllerConfig(
    recovery=RecoveryConfig(enabled=True, min_single_support=0.25),
    stabilizer=StabilizerConfig(dcm_gain=4.0),
    gait=GaitConfig(single_support=0.45, double_support=0.04),
)

#: preset name → the controller's config (see the module docstring's table)
CONTROLLER_PRESETS: dict[str, ControllerConfig] = {
    CLASSIC_PRESET: ControllerConfig(),
    "step-adjust": ControllerConfig(step_adjust=_STEP_ADJUST),
    "step-timing": ControllerConfig(step_adjust=_STEP_TIMING),
    "step-timing-dcm4": ControllerConfig(
        step_adjust=_STEP_TIMING, stabilizer=StabilizerConfig(dcm_gain=4.0)
    ),
    "recovery": ControllerConfig(
        recovery=RecoveryConfig(enabled=True), stabilizer=StabilizerConfig(dcm_gain=4.0)
    ),
    "quick-recovery": _QUICK_RECOVERY,
    "cross-over": dataclasses.replace(
        _QUICK_RECOVERY,
        recovery=dataclasses.replace(_QUICK_RECOVERY.recovery, cross_over=True),
        gait=dataclasses.replace(_QUICK_RECOVERY.gait, keep_out_length=0.14),
    ),
}
_CROSS_OVER = CONTROLLER_PRESETS["cross-over"]
#: the swing leg's ZMP gain of the preset (s²): the G1 model's 0.0037 (lipgym.robots.
#: swing_zmp_gain) walks 0.5 m/s on 7/10 seeds for 30 s, 0.005–0.0075 on 19–20/20 for 60 s,
#: 0.01 falls within 8 s (docs/walking.md, "The swinging leg's ZMP")
SWING_ZMP_GAIN = 0.006
CONTROLLER_PRESETS["swing-zmp"] = dataclasses.replace(
    _CROSS_OVER, gait=dataclasses.replace(_CROSS_OVER.gait, swing_zmp_gain=SWING_ZMP_GAIN)
)
#: 0.3, 0.5 and 0.7 walk the random joystick for 60 s on 20/20 seeds, 1.0 on 14/20, 0 on 18/20
CONTROLLER_PRESETS["stance-yaw"] = dataclasses.replace(
    CONTROLLER_PRESETS["swing-zmp"], stance_yaw_feedback=0.5
)
_STANCE_YAW = CONTROLLER_PRESETS["stance-yaw"]
CONTROLLER_PRESETS["sidestep"] = dataclasses.replace(
    _STANCE_YAW,
    gait=dataclasses.replace(
        _STANCE_YAW.gait, max_step_lateral=0.2, max_lateral_change=0.1, max_turn_change=0.2
    ),
)

_SIDESTEP = CONTROLLER_PRESETS["sidestep"]
#: the cadence schedule of the preset: above this forward speed (m/s) the steps shorten
CADENCE_SPEED = 0.8
#: the fast gait of the preset (5 cm swings, pelvis attitude gain 6) above this speed (m/s)
FAST_SPEED = 0.6
CONTROLLER_PRESETS["cadence"] = dataclasses.replace(
    _SIDESTEP,
    gait=dataclasses.replace(
        _SIDESTEP.gait,
        cadence_speed=CADENCE_SPEED,
        min_step_duration=0.3,
        max_step_forward=0.42,
        fast_speed=FAST_SPEED,
        fast_swing_height=0.05,
    ),
    stabilizer=dataclasses.replace(_SIDESTEP.stabilizer, fast_attitude_gain=6.0),
    recovery=dataclasses.replace(_SIDESTEP.recovery, fast_reach_margin=0.1),
)


def controller_preset(name: str) -> ControllerConfig:
    """The controller config of preset ``name``; :class:`ConfigError` naming the presets."""
    if name not in CONTROLLER_PRESETS:
        raise ConfigError(
            f"controller preset must be one of {sorted(CONTROLLER_PRESETS)}, got {name!r}"
        )
    return CONTROLLER_PRESETS[name]


def preset_name(config: ControllerConfig | dict[str, Any]) -> str | None:
    """The preset a controller config is (a :class:`ControllerConfig` or its ``asdict`` /
    JSON form, lists for tuples); None where it matches none. A stored config without a field
    the controller has since gained counts as having that field's default."""
    stored = _leaves(config if isinstance(config, dict) else dataclasses.asdict(config))
    default = _leaves(dataclasses.asdict(ControllerConfig()))
    for name, preset in CONTROLLER_PRESETS.items():
        want = _leaves(dataclasses.asdict(preset))
        if all(_same(stored.get(k, default[k]), v) for k, v in want.items()):
            return name
    return None


def _leaves(d: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, list | tuple) and isinstance(b, list | tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return a == b
