"""The DeepGuard spec language: requirements, bands, guard levels and timing as YAML.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> load_spec(shipped_spec_path()).levels.L2.actions
('self_healing', 'lane_departure_warning', 'speed_reduction')
"""

from .errors import CalibrationError, DeepGuardError, DeepGuardWarning, SpecError
from .loader import SHIPPED_SPECS, load_spec, parse_spec, parse_yaml_model, shipped_spec_path
from .model import (
    ACTIONS,
    HUMAN_EVENTS,
    LEVEL_NAMES,
    WARN_ZONE,
    ActionParams,
    Bands,
    EmergencyBrake,
    LaneKeeping,
    Level,
    Levels,
    NoCollision,
    Override,
    Spec,
    SpeedReduction,
    Timing,
)
from .v2 import ActionDef, LevelV2, Signal, SpecV2, SpeedLimit, TimingV2, Vehicle
from .verdict import NOMINAL_ZONE, ResolvedBands, Verdict

#: Any guard spec: version 1 (one score, three levels) or version 2 (signals, any levels).
AnySpec = Spec | SpecV2


def json_schema() -> dict:
    """JSON Schema of a spec document, v1 or v2 (for editor autocompletion).

    >>> schema = json_schema()
    >>> schema["title"], [ref["$ref"].rsplit("/", 1)[-1] for ref in schema["anyOf"]]
    ('Spec', ['Spec', 'SpecV2'])
    """
    from pydantic import TypeAdapter

    schema = TypeAdapter(AnySpec).json_schema(by_alias=True)
    schema["title"] = "Spec"
    schema["description"] = "A DeepGuard guard spec: spec_version 1 (default) or 2"
    return schema


__all__ = [
    "ACTIONS",
    "ActionDef",
    "AnySpec",
    "LevelV2",
    "Signal",
    "SpecV2",
    "SpeedLimit",
    "TimingV2",
    "Vehicle",
    "HUMAN_EVENTS",
    "LEVEL_NAMES",
    "NOMINAL_ZONE",
    "SHIPPED_SPECS",
    "WARN_ZONE",
    "ActionParams",
    "Bands",
    "CalibrationError",
    "DeepGuardError",
    "DeepGuardWarning",
    "EmergencyBrake",
    "LaneKeeping",
    "Level",
    "Levels",
    "NoCollision",
    "Override",
    "ResolvedBands",
    "Spec",
    "SpecError",
    "SpeedReduction",
    "Timing",
    "Verdict",
    "json_schema",
    "load_spec",
    "parse_spec",
    "parse_yaml_model",
    "shipped_spec_path",
]
