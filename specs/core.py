"""The one guard model: any graded guard over several signals.

Every spec the toolkit reads becomes a :class:`GuardSpec`: a ``spec_version: 2`` document is
one as written; a ``spec_version: 1`` document (one score, bands B1-B3, levels L1-L3) is
translated by the v1 front end (:mod:`deepguard.specs.v1`) into one with a single signal
``novelty``. A guard declares named ``signals`` (ordered cut points on an ``error`` or ``far``
scale; a faulted signal is read as its ``fault_band``), the vehicle's speed cut points (the
lowest zone is *stopped*), named actions composed from restriction primitives, any number of
``levels`` (least restrictive first) with trigger conditions over signal bands and speed zones,
and optional hand-written ``overrides`` of single transitions (the prover judges them).

>>> spec = GuardSpec.model_validate({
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
import math
from collections.abc import Callable
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    SerializerFunctionWrapHandler,
    StrictBool,
    field_validator,
    model_serializer,
    model_validator,
)

from .conditions import Condition, compile_condition
from .errors import CalibrationError
from .floors import MIN_BRAKE_DWELL_S
from .model import (
    HumanEvent,
    LocatedValueError,
    Requirement,
    SpeedLimit,
    _finite,
    _Frozen,
    unique_actions,
)
from .resume import Resume
from .verdict import ResolvedBands

#: Bounds of the schema: together with :data:`MAX_CELLS` they keep every admissible spec
#: provable in well under 60 s (measured worst cases in docs/spec-language.md).
MAX_SIGNALS = 4
MAX_CUTS = 6
MAX_SPEED_CUTS = 4
MAX_LEVELS = 8
#: Largest ``recover_after`` (v1's bound: its largest machine has 4,504 states).
MAX_RECOVER_AFTER = 2000
#: Largest ``timing.warning_after`` (self-healing steps).
MAX_HEAL_STEPS = 500
#: Most states × input symbols of a compiled automaton.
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
#: ``fault_level: NOMINAL``: a fault adds no level floor (the faulted signal's band decides).
NO_FAULT_FLOOR = "NOMINAL"
_NAME = r"^[A-Za-z][A-Za-z0-9_-]{0,31}$"
_BAND_NAME = r"^[A-Za-z][A-Za-z0-9_-]{0,30}\+?$"


class Signal(_Frozen):
    """One named input: ordered cut points (band name -> value); the band below is ``N``.

    ``scale: error``: absolute scores, strictly increasing; ``scale: far``: false-alarm rates in
    (0, 1), strictly decreasing, resolved by this signal's own calibration. A faulted signal is
    read as ``fault_band`` (default: its top band). A ``decisive`` signal (the default) must
    stop the car on its own at its top band; an ``advisory`` one is declared never to.

    >>> Signal(cuts={"B1": 0.05, "B2": 0.06}).resolve().zones
    ('N', 'B1', 'B2')
    """

    scale: Literal["error", "far"] = "error"
    cuts: dict[Annotated[str, Field(pattern=_BAND_NAME)], Annotated[float, _finite(gt=0)]] = Field(
        min_length=1, max_length=MAX_CUTS
    )
    fault_band: str | None = None
    role: Literal["decisive", "advisory"] = "decisive"
    decides: tuple[str, ...] | None = Field(
        default=None,
        description="requirements a decisive signal protects on its own: its top band alone "
        "must reach a braking level that protects them (default: every requirement)",
    )
    measures: str | None = Field(
        default=None,
        description="the requirement whose quantity this signal measures (e.g. |cte| in metres "
        "for a lane_keeping bound): its cut points must lie below that requirement's limit",
    )
    tail: Literal["gamma", "pot", "empirical", "auto"] = Field(
        default="gamma",
        description="how a ``far`` cut is placed on the nominal scores (deepguard.monitors."
        "tail): the Gamma fit (default), peaks over threshold with a generalized Pareto "
        "tail, the empirical quantile, or ``auto`` (the Gamma where it fits the tail, else "
        "POT, else the empirical quantile)",
    )
    description: str = ""

    @model_serializer(mode="wrap")
    def _drop_default_tail(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        # a spec without ``tail`` dumps (and hashes) as it did before the field existed
        data = handler(self)
        if isinstance(data, dict) and data.get("tail") == "gamma":
            data.pop("tail")
        return data

    @field_validator("cuts")
    @classmethod
    def _ordered(cls, cuts: dict[str, float], info: Any) -> dict[str, float]:
        if "N" in cuts:
            raise ValueError("'N' is the nominal band below the first cut; do not declare it")
        if "fault" in cuts:  # Decision.band reads a faulted signal as "signal=fault"
            raise LocatedValueError(
                "'fault' names a faulted signal (Decision.band 'signal=fault'): rename the band",
                ("fault",),
            )
        values = list(cuts.values())
        scale = info.data.get("scale", "error")
        if scale == "far" and any(not v < 1 for v in values):
            raise ValueError(f"false-alarm rates must lie in (0, 1), got {values}")
        wrong = (lambda a, b: b <= a) if scale == "error" else (lambda a, b: b >= a)
        if any(wrong(a, b) for a, b in zip(values, values[1:])):
            order = "increasing" if scale == "error" else "decreasing"
            raise ValueError(f"cut points must be strictly {order} (scale: {scale}): {cuts}")
        return cuts

    @model_validator(mode="after")
    def _tail_places_far_cuts(self) -> Signal:
        if self.tail != "gamma" and self.scale != "far":
            raise LocatedValueError(
                f"tail {self.tail!r} places false-alarm-rate cuts: this signal's cuts are "
                "absolute scores (scale: error)",
                ("tail",),
            )
        return self

    @model_validator(mode="after")
    def _known_fault_band(self) -> Signal:
        if self.fault_band is not None and self.fault_band not in self.zones:
            raise LocatedValueError(
                f"fault_band {self.fault_band!r} is not a band of this signal "
                f"({', '.join(self.zones)})",
                ("fault_band",),
            )
        return self

    @property
    def zones(self) -> tuple[str, ...]:
        """Band names, lowest first, ``N`` included."""
        return ("N", *self.cuts)

    @property
    def fault_zone(self) -> int:
        """Index of the band a fault of this signal is read as."""
        return self.zones.index(self.fault_band) if self.fault_band else len(self.cuts)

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


class ActionDef(_Frozen):
    """A named action: restriction primitives of O (each optional, all only restrict)."""

    max_throttle: Annotated[float, _finite(ge=0, le=1)] = 1.0
    min_brake: Annotated[float, _finite(ge=0, le=1)] = 0.0
    warning: StrictBool = False
    handover: StrictBool = False
    speed_limit: SpeedLimit | None = None
    description: str = ""


class LevelV2(_Frozen):
    """One guard level (levels are listed least restrictive first).

    ``heal_unless`` (first level only): while it holds, self-healing is skipped and the level
    applies at once (v1's warning cut ``B1+``).
    """

    name: Annotated[str, Field(pattern=_NAME)]
    trigger: Condition
    protects: tuple[str, ...] = Field(min_length=1)
    actions: tuple[str, ...] = Field(min_length=1)
    recover_after: Annotated[int | None, Field(ge=1, le=MAX_RECOVER_AFTER, strict=True)] = None
    latched: StrictBool = False
    heal_unless: Condition | None = None
    description: str = ""

    @field_validator("actions")
    @classmethod
    def _unique(cls, actions: tuple[str, ...]) -> tuple[str, ...]:
        return unique_actions(actions)


class TimingV2(_Frozen):
    """Default timing, in control steps."""

    warning_after: Annotated[int, Field(ge=0, le=MAX_HEAL_STEPS, strict=True)] = 5
    recover_after: Annotated[int, Field(ge=1, le=MAX_RECOVER_AFTER, strict=True)] = 25
    fps: Annotated[float, _finite(gt=0)] = 50.0


class Override(_Frozen):
    """A hand-written transition that replaces the compiled one (the prover checks it).

    ``from`` names a state (``slow.r3``) or a level (all of its driving states); ``to`` a state
    or a level (its entry state). It applies on the symbols whose signals have the ``bands``
    given (a band name or ``fault``; a signal not named matches any value), whose stopped flag
    is ``stopped`` (any when unset) and whose human event is ``human``.
    """

    from_: Annotated[str, Field(alias="from", min_length=1)]
    to: Annotated[str, Field(min_length=1)]
    bands: dict[str, str] = Field(default_factory=dict)
    stopped: StrictBool | None = None
    human: HumanEvent = "none"


class GuardSpec(_Frozen):
    """A guard spec: several signals, any number of levels, typed actions.

    ``spec_version`` is the language the document was written in (1: translated by the v1
    front end; 2: as written).
    """

    spec_version: Literal[1, 2]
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
        default=None,
        description="level a fault in any signal demands at least (default: the top level; "
        "NOMINAL: no floor, the faulted signal's fault_band decides)",
    )
    timing: TimingV2 = TimingV2()
    overrides: tuple[Override, ...] = ()
    resume: Resume | None = Field(
        default=None,
        description="when the ADS may get control back after a stop or a fallback "
        "(docs/spec-language.md, 'Resuming the ADS'); none: only a re-engage at a step that "
        "demands no level",
    )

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
        if self.resume is not None:
            targets.add(self.resume.speed_cap.target)
        return tuple(sorted({self.vehicle.stop_speed, *self.vehicle.speed_cuts, *targets}))

    @property
    def fault_level_number(self) -> int:
        """1-based number of the level a fault demands at least (0: no floor)."""
        names = [lv.name for lv in self.levels]
        if self.fault_level == NO_FAULT_FLOOR:
            return 0
        return names.index(self.fault_level) + 1 if self.fault_level else len(names)

    def decided(self, signal: str) -> tuple[str, ...]:
        """The requirements ``signal`` decides on its own (``()`` for an advisory signal).

        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> aware = load_spec(shipped_spec_path("deepguard-aware"))
        >>> aware.decided("novelty"), aware.decided("cte")
        ((), ('SR1', 'SR2'))
        """
        declared = self.signals[signal]
        if declared.role == "advisory":
            return ()
        return declared.decides if declared.decides is not None else tuple(self.requirements)

    def heal_forget(self) -> int:
        """Consecutive calm steps after which a self-healing episode is over (its count of
        tolerated anomalous steps forgotten): the first level's recovery bound (the default
        ``timing.recover_after`` when the first level is latched), but never less than
        :data:`~deepguard.specs.floors.MIN_BRAKE_DWELL_S` seconds of steps — an anomaly that
        returns within half a second is counted, not healed again.

        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> load_spec(shipped_spec_path()).heal_forget()  # recover_after 25 at 50 fps
        25
        """
        least = math.ceil(MIN_BRAKE_DWELL_S * self.timing.fps - 1e-9)
        return max(self.recover_bound(1) or self.timing.recover_after, least)

    def action(self, name: str) -> ActionDef | None:
        """The restriction of action ``name`` (``None`` for a behaviour)."""
        if name in self.actions:
            return self.actions[name]
        if name in BUILTIN_ACTIONS:
            return ActionDef(**BUILTIN_ACTIONS[name])
        return None

    def triggers(self) -> tuple[Any, ...]:
        """The compiled trigger of every level, in level order."""
        return tuple(self.trigger(i) for i in range(len(self.levels)))

    def trigger(self, index: int) -> Any:
        """The compiled trigger of level ``index`` (0-based); a located error if it is bad."""
        return compile_condition(self.levels[index].trigger, self, ("levels", index, "trigger"))

    def heal_unless(self) -> Any:
        """The compiled ``heal_unless`` of the first level, or ``None``."""
        cond = self.levels[0].heal_unless
        return None if cond is None else compile_condition(cond, self, ("levels", 0, "heal_unless"))

    def heal_steps(self) -> int:
        """Self-healing steps of the first level (0: it applies at once)."""
        first = self.levels[0]
        return (
            self.timing.warning_after
            if "self_healing" in first.actions and len(self.levels) > 1
            else 0
        )

    def recover_bound(self, number: int) -> int | None:
        """Calm steps to leave level ``number`` (1-based); ``None`` when it is latched."""
        if number == len(self.levels):
            return None
        level = self.levels[number - 1]
        return None if level.latched else (level.recover_after or self.timing.recover_after)

    def cells(self) -> tuple[int, int]:
        """(states, input symbols) of the compiled automaton."""
        symbols = 3 * (len(self.speed_cuts) + 1)
        for signal in self.signals.values():
            symbols *= len(signal.cuts) + 2  # bands and the fault value
        heal_states = self.heal_steps() * self.heal_forget() if self.heal_steps() else 0
        states = 2 + ("safe_disengagement" in self.levels[-1].actions) + heal_states
        for number in range(1, len(self.levels)):
            states += self.recover_bound(number) or 1
        if self.resume is not None:  # MANUAL.c1 ... and the resumed states
            resumed = self.recover_bound(len(self.levels) - 1) or self.timing.recover_after
            states += self.resume.after - 1 + resumed
        return states + 1, symbols

    @model_validator(mode="after")
    def _cross_references(self) -> GuardSpec:
        from .core_checks import check_spec

        check_spec(self)
        return self

    def canonical_json(self) -> str:
        """Canonical JSON (sorted keys, aliases): the input of :meth:`sha256` (a spec without
        ``resume`` hashes as it did before the field existed)."""
        body = self.model_dump(mode="json", by_alias=True)
        if body.get("resume", 0) is None:
            del body["resume"]
        return json.dumps(body, sort_keys=True)

    def sha256(self) -> str:
        """Content hash of the spec, recorded in certificates."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()


#: The name the v2 language used for the one model (kept for existing code).
SpecV2 = GuardSpec
