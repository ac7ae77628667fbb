"""Step timing scheduled by the command: cadence rising with speed, within the step limits.

A step of duration ``T`` advances the walking path by ``v_x T`` forward, turns it by ``ω T``, and
every second step (the leading foot's) moves it ``2 v_y T`` sideways (:func:`~lipgym.gait.
footsteps.next_footstep`), so the footsteps' mean velocity is the command as long as none of
these is clipped by a per-step limit of :class:`~lipgym.gait.config.GaitConfig`. With a fixed
``T`` a fast command is clipped; the schedule instead shortens the step:

- **cadence**: above ``cadence_speed`` the step lasts ``T_nom · sqrt(cadence_speed / |v_x|)``,
  so step length and step frequency both grow as ``sqrt(|v_x|)`` (human walking scales so:
  step length ∝ v^0.5 and cadence ∝ v^0.5 over the usual speeds);
- **limits**: ``T`` is the longest duration at most that which keeps ``|v_x| T`` within
  ``max_step_forward`` (``max_step_backward`` walking backward), ``2 |v_y| T`` within
  ``max_step_lateral`` and ``|ω| T`` within ``max_step_yaw``;
- the double support keeps its nominal duration; a step shorter than ``min_step_duration`` is
  not planned, nor one whose swing would need a mean horizontal foot speed ``2 |v| T / T_single``
  above ``max_swing_speed`` (it grows as the step shortens, so it is checked, not solved for):
  such a command is **unplannable** and :func:`check_plannable` raises naming the limit.

With ``cadence_speed = 0`` (the presets before the schedule) the timing is the nominal one for
every command, and a command a per-step limit would clip is unplannable in the same way. Within
the nominal envelope the schedule returns the nominal timing bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lipgym.errors import ConfigError
from lipgym.gait.config import Command, GaitConfig

__all__ = [
    "StepTiming",
    "UnplannableCommand",
    "check_plannable",
    "check_range_plannable",
    "is_fast",
    "range_corners",
    "step_timing",
    "swing_height",
]

_TOL = 1e-9  # relative slack on a limit met exactly (m, rad)


class UnplannableCommand(ConfigError):
    """A command the gait cannot plan within its limits (the message names the limit)."""


@dataclass(frozen=True)
class StepTiming:
    """The timing of a step (s): single support, then the double support after its landing."""

    single_support: float
    double_support: float

    @property
    def duration(self) -> float:
        """Single plus double support (s), as :attr:`GaitConfig.step_duration`."""
        return self.single_support + self.double_support


def _bounds(command: Command, config: GaitConfig) -> list[tuple[float, str]]:
    """Each per-step limit that binds ``command`` as the longest step duration (s) it allows,
    with the limit's field name (:func:`_describe` words it)."""
    out: list[tuple[float, str]] = []
    vx, vy, w = command.vx, command.vy, command.yaw_rate
    if vx > 0.0:
        out.append((config.max_step_forward / vx, "max_step_forward"))
    elif vx < 0.0:
        out.append((config.max_step_backward / -vx, "max_step_backward"))
    if vy != 0.0:
        out.append((config.max_step_lateral / (2.0 * abs(vy)), "max_step_lateral"))
    if w != 0.0:
        out.append((config.max_step_yaw / abs(w), "max_step_yaw"))
    return out


def _describe(name: str, config: GaitConfig) -> str:
    """The per-step limit ``name`` of ``config`` with its value and unit, for a message."""
    value = getattr(config, name)
    if name == "max_step_lateral":
        return f"{name} {value} m (per stride: 2 |vy| T)"
    return f"{name} {value} {'rad' if name == 'max_step_yaw' else 'm'}"


def _swing_speed(command: Command, config: GaitConfig, duration: float) -> float:
    """The swing's mean horizontal foot speed (m/s) on steps of ``duration``: each foot travels
    about ``2 |v| T`` (from a step behind to a step ahead) in the single support."""
    single = duration - config.double_support
    travel = 2.0 * math.hypot(command.vx, command.vy) * duration
    return math.inf if single <= 0.0 else travel / single


def _schedule(command: Command, config: GaitConfig) -> tuple[float, str | None]:
    """The scheduled step duration (s) and the limit it cannot meet (None: plannable).

    The per-step limits are upper bounds on the duration; the swing speed, ``2 |v| T / (T −
    T_ds)``, only grows as the step shortens, so it is checked at the longest duration left.
    """
    nominal = config.step_duration
    bounds = _bounds(command, config)
    if config.cadence_speed > 0.0:
        duration, floor = nominal, config.min_step_duration
        if abs(command.vx) > config.cadence_speed:
            duration = nominal * math.sqrt(config.cadence_speed / abs(command.vx))
        duration = min([duration, *(b for b, _ in bounds)])
        short = [d for b, d in bounds if b < floor * (1.0 - _TOL)]
        where = f"at min_step_duration {floor:g} s"
    else:
        duration = nominal
        short = [d for b, d in bounds if b < nominal * (1.0 - _TOL)]
        where = f"at the fixed step duration {nominal:g} s"
    if short:
        return duration, f"{_describe(short[0], config)} {where}"
    swing = _swing_speed(command, config, max(duration, config.min_step_duration))
    if swing > config.max_swing_speed * (1.0 + _TOL):
        return duration, f"max_swing_speed {config.max_swing_speed:g} m/s ({swing:.2f} m/s)"
    return duration, None


def step_timing(command: Command | None, config: GaitConfig) -> StepTiming:
    """The timing of the steps planned for ``command`` (None, a stop: the nominal timing).

    Within every limit at the nominal timing (and at or below ``cadence_speed``) it is
    ``(config.single_support, config.double_support)`` exactly; an unplannable command gets the
    shortest timing the schedule reaches (:func:`check_plannable` says why it falls short).
    """
    if command is None:
        return StepTiming(config.single_support, config.double_support)
    duration, _ = _schedule(command, config)
    if duration == config.step_duration:
        return StepTiming(config.single_support, config.double_support)
    duration = max(duration, config.min_step_duration)
    return StepTiming(duration - config.double_support, config.double_support)


def check_plannable(command: Command, config: GaitConfig, name: str = "command") -> None:
    """Raise :class:`UnplannableCommand` (a :class:`ConfigError`) where the footsteps planned
    for ``command`` would fall short of it: a per-step limit that no step timing the gait
    allows can meet. The message names the command, the limit and the timing."""
    _, limit = _schedule(command, config)
    if limit is not None:
        raise UnplannableCommand(
            f"{name} (vx {command.vx:g} m/s, vy {command.vy:g} m/s, yaw rate "
            f"{command.yaw_rate:g} rad/s) cannot be planned: it needs more than {limit}"
        )


def range_corners(
    vx_range: tuple[float, float],
    vy_range: tuple[float, float],
    yaw_rate_range: tuple[float, float],
) -> list[Command]:
    """The 8 corner commands of a sampling box: the hardest to plan of all the box holds (every
    per-step limit and the swing speed grow with each component's magnitude)."""
    return [
        Command(vx, vy, w)
        for vx in dict.fromkeys(vx_range)
        for vy in dict.fromkeys(vy_range)
        for w in dict.fromkeys(yaw_rate_range)
    ]


def check_range_plannable(
    vx_range: tuple[float, float],
    vy_range: tuple[float, float],
    yaw_rate_range: tuple[float, float],
    config: GaitConfig,
    name: str = "the sampling ranges",
) -> None:
    """Raise :class:`UnplannableCommand` naming ``name``, the corner command and the limit where
    ``config`` cannot plan a command of the box ``vx_range × vy_range × yaw_rate_range`` (m/s,
    m/s, rad/s): its corners (:func:`range_corners`) are the hardest of its commands."""
    for command in range_corners(vx_range, vy_range, yaw_rate_range):
        check_plannable(command, config, f"{name}: the corner command")


def is_fast(command: Command | None, config: GaitConfig) -> bool:
    """Whether ``command`` walks the fast gait: ``|vx|`` above ``config.fast_speed`` (> 0)."""
    return command is not None and 0.0 < config.fast_speed < abs(command.vx)


def swing_height(command: Command | None, config: GaitConfig) -> float:
    """The swing-foot apex height (m) of the steps planned for ``command``:
    ``fast_swing_height`` on the fast gait (:func:`is_fast`), else ``swing_height``."""
    return config.fast_swing_height if is_fast(command, config) else config.swing_height
