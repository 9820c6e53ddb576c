"""What a spec's actions ask of a command, read by the independent oracle, and its judges of
the properties that speak of the spec itself, not of the machine.

An action's effect is read from its definition (a declared action, or a built-in's
parameters) and judged on probe commands (:data:`PROBES`): the throttle it lets through, the
brake it applies and the flags it raises, a ``speed_limit`` resolved at a speed inside each
speed zone. ``levels_restrict``, ``absolute_floors``, ``dwell_floor`` and ``measured_cuts``
are decided here once per spec (a mutant of the table cannot change them), against the floors
as the catalogue states them (:data:`ABSOLUTE_BRAKE_FLOOR`, :data:`STOP_SPEED_CEILING`,
:data:`BRAKE_DWELL_S`), not the spec package's constants.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path("deepguard-aware"))
>>> spec_violations(spec, {1: 25, 2: 25, 3: 25})
{'decisive_signals': False, 'levels_restrict': False, 'absolute_floors': False, \
'dwell_floor': False, 'measured_cuts': False}
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from typing import Any, NamedTuple

from deepguard.enforcer import Command
from deepguard.specs import BUILTIN_ACTIONS, GuardSpec

#: Commands on which edits are compared (steer, throttle, brake).
PROBES: tuple[Command, ...] = tuple(
    Command(0.0, throttle, brake) for throttle in (0.0, 0.3, 1.0) for brake in (0.0, 0.5, 1.0)
)
#: the command that asks for everything: a brake step must cut it to throttle 0
FULL_THROTTLE = Command(0.0, 1.0, 0.0)
#: the floors no spec lowers, as the catalogue states them: an emergency stop brakes at least
#: this much, *stopped* is at most this speed (m/s), a braking level holds this long (s)
ABSOLUTE_BRAKE_FLOOR = 0.5
STOP_SPEED_CEILING = 1.0
BRAKE_DWELL_S = 0.5
#: the action an emergency stop is named by (declared, or the built-in)
EMERGENCY_BRAKE = "emergency_brake"
#: actions that are behaviours of the machine, not edits of the command
BEHAVIOURS = ("self_healing", "safe_disengagement")
LANE_KEEPING = "lane_keeping"
#: a signal declared never to stop the car on its own
ADVISORY = "advisory"
#: how far above the last speed cut the speed of the top speed zone is taken to be (m/s)
ABOVE_LAST_CUT = 1.0
#: slack on the dwell floor, in steps (``recover_after`` is whole steps, ``fps`` a float)
_STEP_SLACK = 1e-9


class Asked(NamedTuple):
    """The most throttle, the least brake and the flags a level's actions allow on a probe."""

    throttle: float
    brake: float
    warning: bool
    handover: bool


#: what level ``n``'s actions ask of a probe command in speed zone ``z``: ``asks(n, z, probe)``
LevelAsks = Callable[[int, int, Command], Asked]
#: what a set of actions does to every probe of :data:`PROBES`, in order
Effect = tuple[Asked, ...]


def zone_speed(speed_cuts: Sequence[float], zone: int) -> float:
    """A speed inside speed zone ``zone`` (zone ``j`` is ``cut[j-1] < speed <= cut[j]``): its
    upper bound, or a little above the last cut for the top zone.

    >>> zone_speed((0.5, 15.0), 0), zone_speed((0.5, 15.0), 2)
    (0.5, 16.0)
    """
    return speed_cuts[zone] if zone < len(speed_cuts) else speed_cuts[-1] + ABOVE_LAST_CUT


class _Primitives(NamedTuple):
    """A built-in action's restriction primitives (the defaults restrict nothing)."""

    max_throttle: float = 1.0
    min_brake: float = 0.0
    warning: bool = False
    handover: bool = False
    speed_limit: Any = None


def restrictions(spec: GuardSpec, actions: Sequence[str]) -> list[Any]:
    """The restriction primitives of the named actions (behaviours have none): a declared
    action's definition, or a built-in's parameters."""
    found: list[Any] = []
    for name in actions:
        if name in spec.actions:
            found.append(spec.actions[name])
        elif name in BUILTIN_ACTIONS:
            found.append(_Primitives(**BUILTIN_ACTIONS[name]))
    return found


def asked_of(primitives: Sequence[Any], speed: float, probe: Command) -> Asked:
    """What a set of restrictions lets through of ``probe`` at ``speed``: throttle capped, brake
    floored, flags raised; a speed limit brakes above its target and caps throttle below it.

    >>> asked_of([_Primitives(max_throttle=0.1, warning=True)], 3.0, Command(0.0, 0.5, 0.0))
    Asked(throttle=0.1, brake=0.0, warning=True, handover=False)
    """
    throttle, brake, warning, handover = probe.throttle, probe.brake, False, False
    for r in primitives:
        throttle, brake = min(throttle, r.max_throttle), max(brake, r.min_brake)
        warning, handover = warning or r.warning, handover or r.handover
        limit = r.speed_limit
        if limit is not None and speed > limit.target:
            throttle, brake = 0.0, max(brake, limit.brake)
        elif limit is not None:
            throttle = min(throttle, limit.hold_throttle)
    return Asked(throttle, brake, warning, handover)


def level_asks(spec: GuardSpec) -> LevelAsks:
    """What level ``n``'s actions ask of a probe in speed zone ``z`` (see :data:`LevelAsks`)."""
    primitives = [restrictions(spec, level.actions) for level in spec.levels]
    speeds = spec.speed_cuts

    def asks(number: int, zone: int, probe: Command) -> Asked:
        return asked_of(primitives[number - 1], zone_speed(speeds, zone), probe)

    return asks


def effect(spec: GuardSpec, actions: Sequence[str], zone: int) -> Effect:
    """What ``actions`` do to every probe in speed zone ``zone``."""
    primitives, speed = restrictions(spec, actions), zone_speed(spec.speed_cuts, zone)
    return tuple(asked_of(primitives, speed, probe) for probe in PROBES)


#: what no action does to the probes
UNCHANGED: Effect = tuple(Asked(p.throttle, p.brake, False, False) for p in PROBES)


def no_less_restrictive(strong: Effect, weak: Effect) -> bool:
    """``strong`` lets no probe through with more throttle, less brake or fewer flags."""
    return all(
        a.throttle <= b.throttle
        and a.brake >= b.brake
        and a.warning >= b.warning
        and a.handover >= b.handover
        for a, b in zip(strong, weak)
    )


def emergency_floor(spec: GuardSpec, asks: LevelAsks) -> float:
    """The least brake a brake step applies: the top level's own in its weakest speed zone, or
    — when it asks for none — the ``emergency_brake`` action's (declared, or the built-in);
    never below the absolute :data:`ABSOLUTE_BRAKE_FLOOR`.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> spec = load_spec(shipped_spec_path())
    >>> emergency_floor(spec, level_asks(spec))
    0.8
    """
    zones = range(len(spec.speed_cuts) + 1)
    own = min(asks(len(spec.levels), zone, FULL_THROTTLE).brake for zone in zones)
    if own <= 0.0:
        declared = spec.actions.get(EMERGENCY_BRAKE)
        builtin = float(BUILTIN_ACTIONS[EMERGENCY_BRAKE]["min_brake"])
        own = declared.min_brake if declared is not None and declared.min_brake > 0 else builtin
    return max(own, ABSOLUTE_BRAKE_FLOOR)


# -- the properties of the spec itself ----------------------------------------------------------
def levels_restrict_violated(spec: GuardSpec) -> bool:
    """Some level is, in some speed zone, not strictly more restrictive than the level below
    (the first: than no guard), or lists an action that changes no probe there."""
    for zone in range(len(spec.speed_cuts) + 1):
        below = UNCHANGED
        for level in spec.levels:
            edits = [a for a in level.actions if a not in BEHAVIOURS]
            if any(effect(spec, (action,), zone) == UNCHANGED for action in edits):
                return True
            mine = effect(spec, level.actions, zone)
            if mine == below or not no_less_restrictive(mine, below):
                return True
            below = mine
    return False


def absolute_floors_violated(spec: GuardSpec) -> bool:
    """*Stopped* reaches above :data:`STOP_SPEED_CEILING`, or the top level or the
    ``emergency_brake`` action lets some probe keep throttle or brake below the floor."""
    if spec.vehicle.stop_speed > STOP_SPEED_CEILING:
        return True
    for actions in (spec.levels[-1].actions, (EMERGENCY_BRAKE,)):
        for zone in range(len(spec.speed_cuts) + 1):
            if any(
                out.throttle != 0.0 or out.brake < ABSOLUTE_BRAKE_FLOOR
                for out in effect(spec, actions, zone)
            ):
                return True
    return False


def dwell_steps(fps: float) -> int:
    """The fewest whole steps at ``fps`` frames per second that last :data:`BRAKE_DWELL_S`.

    >>> dwell_steps(50.0), dwell_steps(15.0), dwell_steps(4.0)
    (25, 8, 2)
    """
    return math.ceil(BRAKE_DWELL_S * fps - _STEP_SLACK)


def dwell_floor_violated(spec: GuardSpec, recovery_bounds: Mapping[int, int]) -> bool:
    """A braking level recovers after fewer calm steps than :data:`BRAKE_DWELL_S` takes, or a
    level recovers sooner than the one below it (a level without a bound never recovers)."""
    least, previous = dwell_steps(spec.timing.fps), 0.0
    for number, level in enumerate(spec.levels, 1):
        hold = float(recovery_bounds.get(number, math.inf))
        brakes = any(
            effect(spec, level.actions, zone)[PROBES.index(FULL_THROTTLE)].brake > 0.0
            for zone in range(len(spec.speed_cuts) + 1)
        )
        if brakes and hold < least or hold < previous:
            return True
        previous = hold
    return False


def measured_cuts_violated(spec: GuardSpec) -> bool:
    """A signal that measures a requirement has a cut at or beyond the requirement's limit:
    the cross-track bound, or one wheel more than the wheels allowed off the road."""
    for signal in spec.signals.values():
        if signal.measures is None:
            continue
        requirement = spec.requirements[signal.measures]
        if requirement.kind == LANE_KEEPING:
            limit = requirement.max_cross_track_error
        else:
            limit = requirement.max_wheels_off_road + 1
        if any(cut >= limit for cut in signal.cuts.values()):
            return True
    return False


def undecided(spec: GuardSpec) -> bool:
    """Some requirement is decided by no decisive signal (an advisory signal decides nothing,
    a decisive one its ``decides``, by default every requirement)."""
    decided: set[str] = set()
    for signal in spec.signals.values():
        if signal.role != ADVISORY:
            decided.update(spec.requirements if signal.decides is None else signal.decides)
    return not set(spec.requirements) <= decided


def spec_violations(spec: GuardSpec, recovery_bounds: Mapping[int, int]) -> dict[str, bool]:
    """Property id -> violated, for the properties of the spec itself, and for the part of
    ``decisive_signals`` that speaks of the spec alone (every requirement decided)."""
    return {
        "decisive_signals": undecided(spec),
        "levels_restrict": levels_restrict_violated(spec),
        "absolute_floors": absolute_floors_violated(spec),
        "dwell_floor": dwell_floor_violated(spec, recovery_bounds),
        "measured_cuts": measured_cuts_violated(spec),
    }
