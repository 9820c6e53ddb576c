"""Decisions of the properties issue 19 added over the spec itself: what its levels and
actions do in every speed zone, the absolute floors, dwell times and measured cut points.

They read the spec's declared restrictions (:func:`~deepguard.specs.action_restriction`) and
the floors of :mod:`deepguard.specs.floors`; the machine is not involved, so a mutant of the
automaton cannot change them (like ``nested_actions``).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(shipped_spec_path())))
>>> [decide(m, p).holds for p in CATALOGUE
...  for decide in [DECISIONS.get(p.id)] if decide is not None]
[True, True, True, True]
"""

from __future__ import annotations

import math
from collections.abc import Callable

from deepguard.enforcer import IDENTITY, Edit
from deepguard.specs import (
    BEHAVIOURS,
    MAX_STOP_SPEED,
    MIN_BRAKE_DWELL_S,
    MIN_EMERGENCY_BRAKE,
    LaneKeeping,
    action_restriction,
)

from .catalogue import Property
from .machine import Machine, PropertyResult


def _edit(spec: object, actions: tuple[str, ...], zone: int) -> Edit:
    return Edit(*action_restriction(spec, actions, zone))  # type: ignore[arg-type]


def _zones(spec: object) -> range:
    return range(len(spec.speed_cuts) + 1)  # type: ignore[attr-defined]


def _zone_text(spec: object, zone: int) -> str:
    cuts = spec.speed_cuts  # type: ignore[attr-defined]
    if zone == 0:
        return f"stopped (speed <= {cuts[0]:g})"
    return f"{cuts[zone - 1]:g} < speed" + (f" <= {cuts[zone]:g}" if zone < len(cuts) else "")


def levels_restrict(m: Machine, prop: Property) -> PropertyResult:
    """Every level restricts more than the one below in every zone; every action restricts."""
    spec, cases = m.spec, 0
    for zone in _zones(spec):
        below, below_name = IDENTITY, "no guard"
        for level in spec.levels:
            for action in level.actions:
                if action in BEHAVIOURS:
                    continue
                cases += 1
                if _edit(spec, (action,), zone) == IDENTITY:
                    return PropertyResult(
                        prop,
                        False,
                        cases,
                        f"action {action!r} of level {level.name!r} leaves the command "
                        f"unchanged when {_zone_text(spec, zone)}",
                    )
            edit = _edit(spec, level.actions, zone)
            cases += 1
            if edit == below or not edit.covers(below):
                return PropertyResult(
                    prop,
                    False,
                    cases,
                    f"level {level.name!r} outputs '{edit.describe()}' when "
                    f"{_zone_text(spec, zone)}: not more restrictive than {below_name}'s "
                    f"'{below.describe()}'",
                )
            below, below_name = edit, level.name
    return PropertyResult(prop, True, cases)


def absolute_floors(m: Machine, prop: Property) -> PropertyResult:
    """The emergency brake and the stop speed respect the floors no spec can lower."""
    spec, cases = m.spec, 1
    floor = Edit(max_throttle=0.0, min_brake=MIN_EMERGENCY_BRAKE)
    stop = spec.vehicle.stop_speed
    if stop > MAX_STOP_SPEED:
        return PropertyResult(
            prop,
            False,
            cases,
            f"stop_speed {stop:g} m/s counts the car as stopped (safe to hand over) above the "
            f"absolute {MAX_STOP_SPEED:g} m/s",
        )
    top = spec.levels[-1]
    checked = [(f"the top level {top.name!r}", top.actions)]
    if spec.action("emergency_brake") is not None:
        checked.append(("the action 'emergency_brake'", ("emergency_brake",)))
    for what, actions in checked:
        for zone in _zones(spec):
            cases += 1
            edit = _edit(spec, actions, zone)
            if not edit.covers(floor):
                return PropertyResult(
                    prop,
                    False,
                    cases,
                    f"{what} outputs '{edit.describe()}' when {_zone_text(spec, zone)}: an "
                    f"emergency stop needs throttle 0 and brake >= {MIN_EMERGENCY_BRAKE:g}",
                )
    return PropertyResult(prop, True, cases)


def dwell_floor(m: Machine, prop: Property) -> PropertyResult:
    """Braking levels hold at least ``MIN_BRAKE_DWELL_S``; higher levels hold no shorter."""
    spec, cases = m.spec, 0
    fps = spec.timing.fps
    least = math.ceil(MIN_BRAKE_DWELL_S * fps - 1e-9)
    previous, previous_name = 0.0, ""
    for number, level in enumerate(spec.levels, 1):
        bound = spec.recover_bound(number)
        hold = math.inf if bound is None else float(bound)
        cases += 1
        brakes = any(_edit(spec, level.actions, z).min_brake > 0 for z in _zones(spec))
        if brakes and hold < least:
            return PropertyResult(
                prop,
                False,
                cases,
                f"level {level.name!r} brakes but recovers after {bound} calm step(s) = "
                f"{hold / fps:.3g} s at {fps:g} fps, less than the {MIN_BRAKE_DWELL_S:g} s a "
                f"braking level must hold ({least} steps)",
            )
        if hold < previous:
            return PropertyResult(
                prop,
                False,
                cases,
                f"level {level.name!r} recovers after {bound} calm step(s), sooner than the "
                f"milder {previous_name!r} ({_steps_text(previous)})",
            )
        previous, previous_name = hold, level.name
    return PropertyResult(prop, True, cases)


def _steps_text(hold: float) -> str:
    return "latched" if hold == math.inf else f"{hold:g} calm steps"


def measured_cuts(m: Machine, prop: Property) -> PropertyResult:
    """A signal that measures a requirement's quantity has its cuts below the limit."""
    spec, cases = m.spec, 0
    for name, signal in spec.signals.items():
        cases += 1  # a signal without `measures` is a case that holds: nothing to compare
        if signal.measures is None:
            continue
        requirement = spec.requirements[signal.measures]
        if isinstance(requirement, LaneKeeping):
            breaks, what = requirement.max_cross_track_error, "max_cross_track_error"
        else:
            breaks, what = requirement.max_wheels_off_road + 1, "max_wheels_off_road + 1"
        late = [(band, v) for band, v in signal.cuts.items() if v >= breaks]
        if late:
            bands = ", ".join(f"{band} = {v:g}" for band, v in late)
            return PropertyResult(
                prop,
                False,
                cases,
                f"signal {name!r} measures {signal.measures} but its cut(s) {bands} lie at or "
                f"beyond the requirement's limit ({what} = {breaks:g}): the guard would act "
                "only after the requirement breaks",
            )
    return PropertyResult(prop, True, cases)


DECISIONS: dict[str, Callable[[Machine, Property], PropertyResult]] = {
    "levels_restrict": levels_restrict,
    "absolute_floors": absolute_floors,
    "dwell_floor": dwell_floor,
    "measured_cuts": measured_cuts,
}
