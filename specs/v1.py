"""Spec language v1, the paper's guard: one score, bands ``N < B1 [< B1+] < B2 < B3``, levels
L1-L3 with the paper's actions, timing in control steps, optional hand-written overrides.

A v1 document is validated by :class:`SpecV1` (errors name the v1 field and its YAML line) and
then translated into the one model (:func:`~deepguard.specs.v1_front_end.to_guard_spec`);
:func:`~deepguard.specs.load_spec` does both.

>>> from deepguard.specs import shipped_spec_path
>>> import yaml
>>> doc = SpecV1.model_validate(yaml.safe_load(shipped_spec_path("deepguard").read_text()))
>>> doc.bands.B1, doc.levels.L3.actions[-1]
(0.05, 'safe_disengagement')
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Literal

from pydantic import (
    Field,
    StrictBool,
    ValidationInfo,
    field_validator,
    model_validator,
)

from .model import HumanEvent, LocatedValueError, Requirement, _finite, _Frozen, unique_actions

#: Guard actions of the paper (v1 levels list these only).
Action = Literal[
    "self_healing",
    "lane_departure_warning",
    "speed_reduction",
    "emergency_brake",
    "safe_disengagement",
]
BandName = Literal["B1", "B2", "B3"]
FaultBand = Literal["N", "B1", "B2", "B3"]
LEVEL_NAMES: tuple[str, ...] = ("L1", "L2", "L3")

#: Name of the zone inside B1 at or above ``bands.warn`` (self-healing is skipped there).
WARN_ZONE = "B1+"

_STATE_NAME = r"^(NOMINAL|DISENGAGED|MANUAL|L1|L2|L3|L1\.heal[0-9]+(\.c[0-9]+)?|L[12]\.r[0-9]+)$"

#: Largest ``timing.warning_after`` / ``timing.recover_after``: the compiled machine has
#: 1 + warning_after + 2 * recover_after + 3 states, and the schema's largest timings must
#: still compile and prove in seconds (issue 10: 4,504 states, measured in docs/properties.md).
MAX_WARNING_AFTER = 500
MAX_RECOVER_AFTER = 2000


class Bands(_Frozen):
    """Cut points of the ordered verdict bands ``N < B1 < B2 < B3``.

    ``scale: error`` gives absolute reconstruction-error values (strictly increasing);
    ``scale: far`` gives false-alarm rates in (0, 1), strictly decreasing, resolved into values by
    a calibration (``θ = F⁻¹(1 − FAR)`` of a Gamma fit). ``warn`` optionally splits B1: scores at or
    above it skip self-healing and raise the lane-departure warning at once (the paper's 0.055).
    """

    scale: Literal["error", "far"] = "error"
    B1: Annotated[float, _finite(gt=0)]
    warn: Annotated[float | None, _finite(gt=0)] = None
    B2: Annotated[float, _finite(gt=0)]
    B3: Annotated[float, _finite(gt=0)]

    @field_validator("B1", "warn", "B2", "B3")
    @classmethod
    def _ordered(cls, value: float | None, info: ValidationInfo) -> float | None:
        if value is None:
            return value
        scale = info.data.get("scale", "error")
        if scale == "far" and not value < 1:
            raise ValueError(f"a false-alarm rate must lie in (0, 1), got {value}")
        previous = [
            (name, info.data[name])
            for name in ("B1", "warn", "B2")
            if name != info.field_name and info.data.get(name) is not None
        ]
        order = ("B1", "warn", "B2", "B3")
        for name, other in previous:
            if order.index(name) > order.index(info.field_name):
                continue
            if scale == "error" and not other < value:
                raise ValueError(
                    f"bands out of order: {info.field_name}={value} must be greater than "
                    f"{name}={other} (scale: error is strictly increasing)"
                )
            if scale == "far" and not other > value:
                raise ValueError(
                    f"bands out of order: {info.field_name}={value} must be smaller than "
                    f"{name}={other} (scale: far is strictly decreasing)"
                )
        return value

    @property
    def zones(self) -> tuple[str, ...]:
        """Zone names, lowest first: ``("N", "B1", ["B1+",] "B2", "B3")``."""
        return ("N", "B1") + ((WARN_ZONE,) if self.warn is not None else ()) + ("B2", "B3")


class Level(_Frozen):
    """One guard level: the band that triggers it, what it protects, what it does."""

    trigger: BandName
    protects: tuple[str, ...] = Field(min_length=1)
    actions: tuple[Action, ...] = Field(min_length=1)
    description: str = ""

    @field_validator("actions")
    @classmethod
    def _unique(cls, actions: tuple[str, ...]) -> tuple[str, ...]:
        return unique_actions(actions)


class Levels(_Frozen):
    """The three guard levels of the paper."""

    L1: Level
    L2: Level
    L3: Level

    def by_number(self, number: int) -> Level:
        """Level 1, 2 or 3."""
        return (self.L1, self.L2, self.L3)[number - 1]


class SpeedReduction(_Frozen):
    """Edit of ``speed_reduction``: cap throttle, optionally a light brake."""

    max_throttle: Annotated[float, _finite(ge=0, le=1)] = 0.1
    min_brake: Annotated[float, _finite(ge=0, le=1)] = 0.0


class EmergencyBrake(_Frozen):
    """Edit of ``emergency_brake``: throttle cut and a brake floor."""

    max_throttle: Annotated[float, _finite(ge=0, le=1)] = 0.0
    min_brake: Annotated[float, _finite(gt=0, le=1)] = 0.8


class ActionParams(_Frozen):
    """Parameters of the actions that edit the command."""

    speed_reduction: SpeedReduction = SpeedReduction()
    emergency_brake: EmergencyBrake = EmergencyBrake()


class Timing(_Frozen):
    """Timing of the automaton, in control steps."""

    warning_after: Annotated[
        int,
        Field(
            ge=0,
            le=MAX_WARNING_AFTER,
            strict=True,
            description="self-healing steps tolerated in B1 before the warning",
        ),
    ] = 5
    recover_after: Annotated[
        int,
        Field(
            ge=1,
            le=MAX_RECOVER_AFTER,
            strict=True,
            description="consecutive nominal steps to leave L1/L2",
        ),
    ] = 25
    stop_speed: Annotated[
        float,
        _finite(gt=0),
        Field(description="speed (m/s) at or below which the car counts as stopped"),
    ] = 0.5
    fault_band: Annotated[
        FaultBand, Field(description="band a monitor fault is treated as (fail-safe)")
    ] = "B3"
    fps: Annotated[
        float, _finite(gt=0), Field(description="control steps per second, for reports")
    ] = 50.0


class Override(_Frozen):
    """A hand-written transition that replaces the compiled one (the prover checks it).

    ``from_`` (YAML ``from``) names a state (``L2.r3``) or a level (``L2``: all its states).
    """

    from_: Annotated[str, Field(alias="from", pattern=_STATE_NAME)]
    band: str
    to: Annotated[str, Field(pattern=_STATE_NAME)]
    human: HumanEvent = "none"
    fault: StrictBool | None = None
    stopped: StrictBool | None = None


class SpecV1(_Frozen):
    """A spec_version 1 document: one score, bands B1-B3, levels L1-L3 (read, then translated
    into the one model by :func:`~deepguard.specs.v1_front_end.to_guard_spec`)."""

    spec_version: Literal[1] = 1
    name: Annotated[str, Field(min_length=1)]
    description: str = ""
    requirements: dict[str, Requirement] = Field(min_length=1)
    bands: Bands
    levels: Levels
    actions: ActionParams = ActionParams()
    timing: Timing = Timing()
    overrides: tuple[Override, ...] = ()

    @field_validator("spec_version", mode="before")
    @classmethod
    def _version_is_an_integer(cls, value: object) -> object:
        if isinstance(value, bool):  # YAML `true` is not version 1
            raise ValueError("spec_version must be the integer 1, not a boolean")
        return value

    @model_validator(mode="after")
    def _cross_references(self) -> SpecV1:
        for number, level in enumerate((self.levels.L1, self.levels.L2, self.levels.L3), 1):
            unknown = [r for r in level.protects if r not in self.requirements]
            if unknown:
                raise LocatedValueError(
                    f"names undeclared requirement(s) {unknown}; "
                    f"declared: {sorted(self.requirements)}",
                    ("levels", f"L{number}", "protects"),
                )
        for i, override in enumerate(self.overrides):
            if override.band not in self.bands.zones:
                raise LocatedValueError(
                    f"{override.band!r} is not a band of this spec ({', '.join(self.bands.zones)})",
                    ("overrides", i, "band"),
                )
        return self

    def canonical_json(self) -> str:
        """Canonical JSON (sorted keys, aliases): the input of :meth:`sha256`."""
        return json.dumps(self.model_dump(mode="json", by_alias=True), sort_keys=True)

    def sha256(self) -> str:
        """Content hash of the spec, recorded in certificates."""
        return hashlib.sha256(self.canonical_json().encode()).hexdigest()
