"""The DeepGuard spec language: requirements, bands, guard levels and timing as YAML.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> load_spec(shipped_spec_path()).levels.L2.actions
('self_healing', 'lane_departure_warning', 'speed_reduction')
"""

from .errors import (
    CalibrationError,
    CertificateError,
    DeepGuardError,
    EnforcerError,
    MonitorFault,
    ProofError,
    SpecError,
)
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
from .verdict import NOMINAL_ZONE, ResolvedBands, Verdict


def json_schema() -> dict:
    """JSON Schema of a spec document (for editor autocompletion).

    >>> json_schema()["title"]
    'Spec'
    """
    return Spec.model_json_schema(by_alias=True)


__all__ = [
    "ACTIONS",
    "HUMAN_EVENTS",
    "LEVEL_NAMES",
    "NOMINAL_ZONE",
    "SHIPPED_SPECS",
    "WARN_ZONE",
    "ActionParams",
    "Bands",
    "CalibrationError",
    "CertificateError",
    "DeepGuardError",
    "EmergencyBrake",
    "EnforcerError",
    "LaneKeeping",
    "Level",
    "Levels",
    "MonitorFault",
    "NoCollision",
    "Override",
    "ProofError",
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
