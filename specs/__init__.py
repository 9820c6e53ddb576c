"""The DeepGuard spec language: requirements, signals, guard levels and timing as YAML.

Every spec — ``spec_version: 1`` (the paper's one-score guard) or ``2`` — loads as the one
model :class:`GuardSpec`; a v1 document is translated by the v1 front end
(:mod:`deepguard.specs.v1_front_end`) into a guard with one signal, ``novelty``.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> spec.levels[1].actions
('self_healing', 'lane_departure_warning', 'speed_reduction')
>>> spec.signals["novelty"].zones
('N', 'B1', 'B1+', 'B2', 'B3')
"""

from .conditions import All, Any_, Condition, compile_condition, holds
from .core import (
    BEHAVIOURS,
    BUILTIN_ACTIONS,
    NO_FAULT_FLOOR,
    ActionDef,
    GuardSpec,
    LevelV2,
    Override,
    Signal,
    SpecV2,
    SpeedLimit,
    TimingV2,
    Vehicle,
)
from .errors import CalibrationError, DeepGuardError, DeepGuardWarning, SpecError
from .floors import MAX_STOP_SPEED, MIN_BRAKE_DWELL_S, MIN_EMERGENCY_BRAKE
from .loader import (
    SHIPPED_SPECS,
    load_spec,
    parse_spec,
    parse_yaml_model,
    shipped_spec_path,
    spec_from_data,
    spec_source,
)
from .model import ACTIONS, HUMAN_EVENTS, LaneKeeping, NoCollision
from .restrictions import action_restriction
from .v1 import LEVEL_NAMES, WARN_ZONE, SpecV1
from .v1_front_end import V1_SIGNAL, source_field, to_guard_spec
from .verdict import NOMINAL_ZONE, ResolvedBands, Verdict


def json_schema() -> dict:
    """JSON Schema of a spec document, v1 or v2 (for editor autocompletion).

    >>> schema = json_schema()
    >>> schema["title"], [ref["$ref"].rsplit("/", 1)[-1] for ref in schema["anyOf"]]
    ('Spec', ['SpecV1', 'GuardSpec'])
    """
    from pydantic import TypeAdapter

    schema = TypeAdapter(SpecV1 | GuardSpec).json_schema(by_alias=True)
    schema["title"] = "Spec"
    schema["description"] = "A DeepGuard guard spec: spec_version 1 (default) or 2"
    return schema


__all__ = [
    "ACTIONS",
    "BEHAVIOURS",
    "BUILTIN_ACTIONS",
    "HUMAN_EVENTS",
    "LEVEL_NAMES",
    "MAX_STOP_SPEED",
    "MIN_BRAKE_DWELL_S",
    "MIN_EMERGENCY_BRAKE",
    "NOMINAL_ZONE",
    "NO_FAULT_FLOOR",
    "SHIPPED_SPECS",
    "V1_SIGNAL",
    "WARN_ZONE",
    "ActionDef",
    "All",
    "Any_",
    "CalibrationError",
    "Condition",
    "DeepGuardError",
    "DeepGuardWarning",
    "GuardSpec",
    "LaneKeeping",
    "LevelV2",
    "NoCollision",
    "Override",
    "ResolvedBands",
    "Signal",
    "SpecError",
    "SpecV1",
    "SpecV2",
    "SpeedLimit",
    "TimingV2",
    "Vehicle",
    "Verdict",
    "action_restriction",
    "compile_condition",
    "holds",
    "json_schema",
    "load_spec",
    "parse_spec",
    "parse_yaml_model",
    "shipped_spec_path",
    "source_field",
    "spec_from_data",
    "spec_source",
    "to_guard_spec",
]
