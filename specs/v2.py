"""Spec language v2: any graded guard over several signals (``spec_version: 2``).

A v2 spec declares named ``signals`` (each with its own ordered cut points on an ``error`` or
``far`` scale), the vehicle's speed cut points (the lowest zone is *stopped*), named actions
composed from restriction primitives, and any number of ``levels`` (least restrictive first),
each with a trigger condition over signal bands and speed zones.

>>> spec = SpecV2.model_validate({
...     "spec_version": 2, "name": "two",
...     "requirements": {"SR1": {"kind": "lane_keeping", "max_cross_track_error": 2.0}},
...     "signals": {"novelty": {"cuts": {"B1": 0.05, "B2": 0.06}},
...                 "uncertainty": {"cuts": {"HIGH": 0.4}}},
...     "levels": [
...         {"name": "warn", "trigger": "novelty >= B1", "protects": ["SR1"],
...          "actions": ["lane_departure_warning"]},
...         {"name": "stop", "trigger": {"all": ["novelty >= B2", "uncertainty >= HIGH"]},
...          "protects": ["SR1"], "actions": ["lane_departure_warning", "emergency_brake"]}]})
>>> [lv.name for lv in spec.levels], spec.signal_names
(['warn', 'stop'], ('novelty', 'uncertainty'))
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, StrictBool, field_validator, model_validator

from .errors import CalibrationError
from .model import LocatedValueError, Requirement
from .verdict import ResolvedBands

#: Bounds of the schema: together with :data:`MAX_CELLS` they keep every admissible spec
#: provable in well under 60 s (measured worst cases in docs/spec-language.md).
MAX_SIGNALS = 4
MAX_CUTS = 6
MAX_SPEED_CUTS = 4
MAX_LEVELS = 8
MAX_RECOVER_AFTER_V2 = 500
MAX_HEAL_STEPS = 100
#: Most states × input symbols of a compiled v2 automaton.
MAX_CELLS = 250_000
#: Built-in actions and their restriction primitives (v1 names and v1 default parameters).
BUILTIN_ACTIONS: dict[str, dict[str, Any]] = {
    "lane_departure_warning": {"warning": True},
    "speed_reduction": {"max_throttle": 0.1},
    "emergency_brake": {"max_throttle": 0.0, "min_brake": 0.8},
}
#: Actions that are behaviours of the automaton rather than command edits.
BEHAVIOURS = ("self_healing", "safe_disengagement")
RESERVED_STATES = ("NOMINAL", "DISENGAGED", "MANUAL")
_NAME = r"^[A-Za-z][A-Za-z0-9_-]{0,31}$"
_ATOM = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_-]*)\s*(>=|>|<=)\s*([A-Za-z0-9_.+-]+)\s*$")


def _finite(**constraints: float) -> Any:
    return Field(strict=True, allow_inf_nan=False, **constraints)


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class Signal(_Frozen):
    """One named input: ordered cut points (band name -> value); the band below is ``N``.

    ``scale: error``: absolute scores, strictly increasing; ``scale: far``: false-alarm rates in
    (0, 1), strictly decreasing, resolved by this signal's own calibration.

    >>> Signal(cuts={"B1": 0.05, "B2": 0.06}).resolve().zones
    ('N', 'B1', 'B2')
    """

    scale: Literal["error", "far"] = "error"
    cuts: dict[Annotated[str, Field(pattern=_NAME)], Annotated[float, _finite(gt=0)]] = Field(
        min_length=1, max_length=MAX_CUTS
    )
    description: str = ""

    @field_validator("cuts")
    @classmethod
    def _ordered(cls, cuts: dict[str, float], info: Any) -> dict[str, float]:
        if "N" in cuts:
            raise ValueError("'N' is the nominal band below the first cut; do not declare it")
        values = list(cuts.values())
        scale = info.data.get("scale", "error")
        if scale == "far" and any(not v < 1 for v in values):
            raise ValueError(f"false-alarm rates must lie in (0, 1), got {values}")
        wrong = (lambda a, b: b <= a) if scale == "error" else (lambda a, b: b >= a)
        if any(wrong(a, b) for a, b in zip(values, values[1:])):
            order = "increasing" if scale == "error" else "decreasing"
            raise ValueError(f"cut points must be strictly {order} (scale: {scale}): {cuts}")
        return cuts

    @property
    def zones(self) -> tuple[str, ...]:
        """Band names, lowest first, ``N`` included."""
        return ("N", *self.cuts)

    def resolve(self, threshold_at_far: Callable[[float], float] | None = None) -> ResolvedBands:
        """Cut points in score units (``far`` needs ``threshold_at_far``, e.g. a calibration's
        ``threshold``)."""
        raw = list(self.cuts.values())
        if self.scale == "error":
            return ResolvedBands(cuts=tuple(raw), zones=self.zones, source="error")
        if threshold_at_far is None:
            raise CalibrationError("cuts are false-alarm rates: resolve them with a calibration")
        cuts = tuple(float(threshold_at_far(far)) for far in raw)
        if any(b <= a for a, b in zip(cuts, cuts[1:])):
            raise CalibrationError(f"calibrated thresholds are not strictly increasing: {cuts}")
        return ResolvedBands(cuts=cuts, zones=self.zones, source="far")


class Vehicle(_Frozen):
    """Speed zones: ``speed <= stop_speed`` is *stopped* (zone 0); ``speed_cuts`` split the rest
    (zone ``j`` is ``cut[j-1] < speed <= cut[j]``). Speed targets of actions are added as cuts."""

    stop_speed: Annotated[float, _finite(gt=0)] = 0.5
    speed_cuts: tuple[Annotated[float, _finite(gt=0)], ...] = Field(
        default=(), max_length=MAX_SPEED_CUTS
    )


class SpeedLimit(_Frozen):
    """Slow to and hold ``target`` m/s: above it throttle 0 and brake >= ``brake``; at or below
    it throttle <= ``hold_throttle``. Resolved per speed zone by the compiler: a restriction."""

    target: Annotated[float, _finite(gt=0)]
    brake: Annotated[float, _finite(gt=0, le=1)] = 0.2
    hold_throttle: Annotated[float, _finite(ge=0, le=1)] = 0.3


class ActionDef(_Frozen):
    """A named action: restriction primitives of O (each optional, all only restrict)."""

    max_throttle: Annotated[float, _finite(ge=0, le=1)] = 1.0
    min_brake: Annotated[float, _finite(ge=0, le=1)] = 0.0
    warning: StrictBool = False
    handover: StrictBool = False
    speed_limit: SpeedLimit | None = None
    description: str = ""


class All(_Frozen):
    """Every condition holds."""

    all: tuple[Condition, ...] = Field(min_length=1)


class Any_(_Frozen):
    """At least one condition holds."""

    any: tuple[Condition, ...] = Field(min_length=1)


Condition = Annotated[str, Field(min_length=1)] | All | Any_
All.model_rebuild()
Any_.model_rebuild()


class LevelV2(_Frozen):
    """One guard level (levels are listed least restrictive first)."""

    name: Annotated[str, Field(pattern=_NAME)]
    trigger: Condition
    protects: tuple[str, ...] = Field(min_length=1)
    actions: tuple[str, ...] = Field(min_length=1)
    recover_after: Annotated[int | None, Field(ge=1, le=MAX_RECOVER_AFTER_V2, strict=True)] = None
    latched: StrictBool = False
    description: str = ""

    @field_validator("actions")
    @classmethod
    def _unique(cls, actions: tuple[str, ...]) -> tuple[str, ...]:
        if len(set(actions)) != len(actions):
            raise ValueError(f"an action is listed twice: {list(actions)}")
        return actions


class TimingV2(_Frozen):
    """Default timing, in control steps."""

    warning_after: Annotated[int, Field(ge=0, le=MAX_HEAL_STEPS, strict=True)] = 5
    recover_after: Annotated[int, Field(ge=1, le=MAX_RECOVER_AFTER_V2, strict=True)] = 25
    fps: Annotated[float, _finite(gt=0)] = 50.0


# -- compiled conditions ---------------------------------------------------------------------
def _parse_atom(text: str, spec: SpecV2, loc: tuple[str | int, ...]) -> tuple[str, int, int]:
    match = _ATOM.match(text)
    if not match:
        raise LocatedValueError(
            f"cannot read condition {text!r}: write 'SIGNAL >= BAND' or 'speed > M/S' / "
            "'speed <= M/S'",
            loc,
        )
    left, op, right = match.groups()
    if left == "speed":
        try:
            value = float(right)
        except ValueError:
            raise LocatedValueError(f"speed is compared to a number, got {right!r}", loc) from None
        cuts = spec.speed_cuts
        if value not in cuts or op == ">=":
            raise LocatedValueError(
                f"'speed {op} {right}': use '>' or '<=' with a speed cut point "
                f"({', '.join(f'{c:g}' for c in cuts)}; declare more in vehicle.speed_cuts)",
                loc,
            )
        # zone j is cut[j-1] < speed <= cut[j]: 'speed > cut[i]' is zone >= i + 1
        return ("speed>" if op == ">" else "speed<=", 0, cuts.index(value) + 1)
    if left not in spec.signals:
        raise LocatedValueError(
            f"unknown signal {left!r}; declared: {', '.join(spec.signals)}", loc
        )
    zones = spec.signals[left].zones
    if op != ">=" or right not in zones:
        raise LocatedValueError(
            f"'{left} {op} {right}': a signal condition is 'SIGNAL >= BAND' with a band of "
            f"{left} ({', '.join(zones)})",
            loc,
        )
    return ("band", spec.signal_names.index(left), zones.index(right))


def compile_condition(cond: Condition, spec: SpecV2, loc: tuple[str | int, ...]) -> Any:
    """The condition as nested tuples: atoms, ``("all", ...)`` and ``("any", ...)``."""
    if isinstance(cond, str):
        return _parse_atom(cond, spec, loc)
    if isinstance(cond, All):
        return (
            "all",
            *(compile_condition(c, spec, (*loc, "all", i)) for i, c in enumerate(cond.all)),
        )
    return ("any", *(compile_condition(c, spec, (*loc, "any", i)) for i, c in enumerate(cond.any)))


def holds(cond: Any, bands: tuple[int, ...], speed: int) -> bool:
    """Evaluate a compiled condition on signal bands and a speed zone.

    >>> holds(("any", ("band", 0, 2), ("speed>", 0, 2)), (1,), 2)
    True
    """
    kind = cond[0]
    if kind == "band":
        return bands[cond[1]] >= cond[2]
    if kind == "speed>":
        return speed >= cond[2]
    if kind == "speed<=":
        return speed < cond[2]
    if kind == "all":
        return all(holds(c, bands, speed) for c in cond[1:])
    return any(holds(c, bands, speed) for c in cond[1:])


class SpecV2(_Frozen):
    """A v2 guard spec: several signals, any number of levels, typed actions."""

    spec_version: Literal[2]
    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    requirements: dict[str, Requirement] = Field(min_length=1)
    signals: dict[Annotated[str, Field(pattern=_NAME)], Signal] = Field(
        min_length=1, max_length=MAX_SIGNALS
    )
    vehicle: Vehicle = Vehicle()
    actions: dict[Annotated[str, Field(pattern=_NAME)], ActionDef] = Field(default_factory=dict)
    levels: tuple[LevelV2, ...] = Field(min_length=1, max_length=MAX_LEVELS)
    fault_level: str | None = Field(
        default=None, description="level a fault in any signal demands (default: the top level)"
    )
    timing: TimingV2 = TimingV2()

    @field_validator("spec_version", mode="before")
    @classmethod
    def _integer(cls, value: object) -> object:
        if isinstance(value, bool):
            raise ValueError("spec_version must be an integer, not a boolean")
        return value

    @property
    def signal_names(self) -> tuple[str, ...]:
        """Signal names in declaration order (the order of a symbol's bands)."""
        return tuple(self.signals)

    @property
    def speed_cuts(self) -> tuple[float, ...]:
        """Speed zone boundaries: stop speed, declared cuts and speed-limit targets, sorted."""
        targets = {a.speed_limit.target for a in self.actions.values() if a.speed_limit}
        return tuple(sorted({self.vehicle.stop_speed, *self.vehicle.speed_cuts, *targets}))

    @property
    def fault_level_number(self) -> int:
        """1-based number of the level a fault demands."""
        names = [lv.name for lv in self.levels]
        return names.index(self.fault_level) + 1 if self.fault_level else len(names)

    def action(self, name: str) -> ActionDef | None:
        """The restriction of action ``name`` (``None`` for a behaviour)."""
        if name in self.actions:
            return self.actions[name]
        if name in BUILTIN_ACTIONS:
            return ActionDef(**BUILTIN_ACTIONS[name])
        return None

    def triggers(self) -> tuple[Any, ...]:
        """The compiled trigger of every level, in level order."""
        return tuple(
            compile_condition(lv.trigger, self, ("levels", i, "trigger"))
            for i, lv in enumerate(self.levels)
        )

    def cells(self) -> tuple[int, int]:
        """(states, input symbols) of the compiled automaton."""
        symbols = 3 * (len(self.speed_cuts) + 1)
        for signal in self.signals.values():
            symbols *= len(signal.cuts) + 2  # bands and the fault value
        top = len(self.levels)
        states = 2 + ("safe_disengagement" in self.levels[-1].actions)
        if "self_healing" in self.levels[0].actions and top > 1:
            states += self.timing.warning_after
        for lv in self.levels[:-1]:
            states += 1 if lv.latched else (lv.recover_after or self.timing.recover_after)
        return states + 1, symbols

    @model_validator(mode="after")
    def _cross_references(self) -> SpecV2:
        for i, level in enumerate(self.levels):
            self._check_level(i, level)
        names = [lv.name for lv in self.levels]
        if self.fault_level is not None and self.fault_level not in names:
            raise LocatedValueError(
                f"no level {self.fault_level!r}; levels: {', '.join(names)}", ("fault_level",)
            )
        for name in self.actions:
            if name in BEHAVIOURS:
                raise LocatedValueError(f"{name!r} is a behaviour, not an edit", ("actions", name))
        top = self.levels[-1]
        edit = _join_actions(self, top.actions, 0)
        if edit[0] > 0.0 or edit[1] <= 0.0:
            raise LocatedValueError(
                f"the top level {top.name!r} must brake (throttle 0, a brake floor > 0): add "
                "emergency_brake or an action with max_throttle 0 and min_brake > 0",
                ("levels", len(self.levels) - 1, "actions"),
            )
        states, symbols = self.cells()
        if states * symbols > MAX_CELLS:
            raise LocatedValueError(
                f"the automaton would have {states} states x {symbols} symbols = "
                f"{states * symbols:,} cells, more than the {MAX_CELLS:,} a spec may have "
                "(fewer signals, cut points, speed cuts or shorter recover_after)",
                ("levels",),
            )
        self.triggers()
        return self

    def _check_level(self, i: int, level: LevelV2) -> None:
        names = [lv.name for lv in self.levels]
        if level.name in RESERVED_STATES or names.count(level.name) > 1:
            raise LocatedValueError(
                f"level name {level.name!r} is reserved or repeated", ("levels", i, "name")
            )
        unknown = [r for r in level.protects if r not in self.requirements]
        if unknown:
            raise LocatedValueError(
                f"names undeclared requirement(s) {unknown}; declared: {sorted(self.requirements)}",
                ("levels", i, "protects"),
            )
        known = set(self.actions) | set(BUILTIN_ACTIONS) | set(BEHAVIOURS)
        for j, action in enumerate(level.actions):
            if action not in known:
                raise LocatedValueError(
                    f"unknown action {action!r}; known: {', '.join(sorted(known))}",
                    ("levels", i, "actions", j),
                )

    def canonical_json(self) -> str:
        """Canonical JSON (sorted keys, aliases): the input of :meth:`sha256`."""
        return json.dumps(self.model_dump(mode="json", by_alias=True), sort_keys=True)

    def sha256(self) -> str:
        """Content hash of the spec, recorded in certificates."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()


def _join_actions(
    spec: SpecV2, actions: tuple[str, ...], speed: int
) -> tuple[float, float, bool, bool]:
    """(max_throttle, min_brake, warning, handover) of a set of actions in speed zone ``speed``."""
    cap, floor, warning, handover = 1.0, 0.0, False, False
    cuts = spec.speed_cuts
    for name in actions:
        action = spec.action(name)
        if action is None:
            continue
        cap, floor = min(cap, action.max_throttle), max(floor, action.min_brake)
        warning, handover = warning or action.warning, handover or action.handover
        limit = action.speed_limit
        if limit is not None:
            if speed > cuts.index(limit.target):  # zone j > t is speed > cut t
                cap, floor = 0.0, max(floor, limit.brake)
            else:
                cap = min(cap, limit.hold_throttle)
    return cap, floor, warning, handover


def action_restriction(
    spec: SpecV2, actions: tuple[str, ...], speed: int
) -> tuple[float, float, bool, bool]:
    """Public form of the restriction a set of actions asks for in speed zone ``speed``:
    ``(max_throttle, min_brake, warning, handover)``. A speed limit brakes in the zones above
    its target (``speed > target``) and caps the throttle at or below it.

    >>> spec = SpecV2.model_validate({"spec_version": 2, "name": "s",
    ...     "requirements": {"R": {"kind": "no_collision"}}, "signals": {"x": {"cuts": {"B": 1.0}}},
    ...     "actions": {"to10": {"speed_limit": {"target": 10.0}}},
    ...     "levels": [{"name": "a", "trigger": "x >= B", "protects": ["R"],
    ...                 "actions": ["to10", "emergency_brake"]}]})
    >>> spec.speed_cuts
    (0.5, 10.0)
    >>> action_restriction(spec, ("to10",), 2), action_restriction(spec, ("to10",), 1)
    ((0.0, 0.2, False, False), (0.3, 0.0, False, False))
    """
    return _join_actions(spec, actions, speed)
