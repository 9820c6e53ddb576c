"""The spec language: shipped specs load, malformed specs name the field and the YAML line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from pydantic import ValidationError

from deepguard.proofs.strategies import spec_documents
from deepguard.specs import (
    CalibrationError,
    DeepGuardError,
    GuardSpec,
    SpecError,
    json_schema,
    load_spec,
    parse_spec,
    shipped_spec_path,
    spec_from_data,
)

PAPER = shipped_spec_path("deepguard").read_text()


def test_paper_spec_carries_algorithm_2_values(paper_spec: GuardSpec) -> None:
    novelty = paper_spec.signals["novelty"]
    assert novelty.cuts == {"B1": 0.05, "B1+": 0.055, "B2": 0.059, "B3": 0.069}
    assert novelty.resolve().cuts == (0.05, 0.055, 0.059, 0.069)
    assert paper_spec.levels[0].actions == ("self_healing", "lane_departure_warning")
    assert paper_spec.levels[2].actions[-2:] == ("emergency_brake", "safe_disengagement")


def test_calibrated_spec_resolves_with_a_far_to_threshold_map() -> None:
    novelty = load_spec(shipped_spec_path("deepguard-calibrated")).signals["novelty"]
    assert novelty.scale == "far"
    with pytest.raises(CalibrationError):
        novelty.resolve()
    # any decreasing map FAR -> threshold gives increasing cut points
    resolved = novelty.resolve(lambda far: 1.0 - far)
    assert resolved.cuts == (0.95, 0.975, 0.99, 0.999)
    with pytest.raises(CalibrationError, match="not strictly increasing"):
        novelty.resolve(lambda far: 0.5)


@pytest.mark.parametrize(
    ("edit", "field", "needle"),
    [
        (("  B3: 0.069", "  B3: 0.069\n  B4: 0.08"), "bands.B4", "unknown field 'B4'"),
        (("warning_after: 5", "warning_after: five"), "timing.warning_after", "integer"),
        (("  B2: 0.059", "  B2: 0.052"), "bands.B2", "out of order"),
        (("    trigger: B2", "    trigger: B7"), "levels.L2.trigger", "'B1', 'B2' or 'B3'"),
        (("protects: [SR1]", "protects: [SR9]"), "levels.L1.protects", "undeclared"),
        (("speed_reduction]", "speed_reductio]"), "levels.L2.actions.2", "speed_reductio"),
        (("min_brake: 0.8}", "min_brake: 0}"), "actions.emergency_brake.min_brake", "greater"),
    ],
)
def test_malformed_spec_names_field_and_line(
    edit: tuple[str, str], field: str, needle: str
) -> None:
    text = PAPER.replace(*edit, 1)
    assert text != PAPER
    new_text = edit[1].splitlines()[-1].strip()
    line = next(i for i, row in enumerate(text.splitlines(), 1) if new_text in row)
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="paper.yaml")
    err = info.value
    assert (err.field, err.line) == (field, line), str(err)
    assert needle in str(err)
    assert str(err).startswith(f"paper.yaml:{line}:")


def test_far_bands_must_decrease_and_stay_below_one() -> None:
    text = PAPER.replace("scale: error", "scale: far").replace("B1: 0.05", "B1: 1.5")
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    assert info.value.field == "bands.B1"
    assert "(0, 1)" in str(info.value)


def test_yaml_syntax_error_has_a_line() -> None:
    with pytest.raises(SpecError) as info:
        parse_spec("name: x\nbands: [1,\n")
    assert info.value.line is not None and "invalid YAML" in str(info.value)


def test_non_mapping_document_is_refused() -> None:
    with pytest.raises(SpecError, match="mapping"):
        parse_spec("- just\n- a list\n")


def test_every_problem_is_reported_not_just_the_first() -> None:
    text = PAPER.replace("warning_after: 5", "warning_after: -1").replace(
        "stop_speed: 0.5", "stop_speed: fast"
    )
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    fields = {e.field for e in info.value.errors}
    assert {"timing.warning_after", "timing.stop_speed"} <= fields


def test_missing_file_is_a_spec_error(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="cannot read"):
        load_spec(tmp_path / "nope.yaml")


def test_spec_error_is_under_the_single_root() -> None:
    assert issubclass(SpecError, DeepGuardError)


def test_specs_are_frozen(paper_spec: GuardSpec) -> None:
    with pytest.raises(ValidationError):
        paper_spec.name = "other"  # type: ignore[misc]


def test_json_schema_forbids_unknown_keys_and_covers_every_section() -> None:
    schema = json_schema()  # issue 11: anyOf the v1 and v2 documents
    v1, v2 = schema["$defs"]["SpecV1"], schema["$defs"]["GuardSpec"]
    assert v1["additionalProperties"] is False and v2["additionalProperties"] is False
    assert {"requirements", "bands", "levels", "timing", "actions", "overrides"} <= set(
        v1["properties"]
    )
    assert {"signals", "vehicle", "levels", "actions", "fault_level"} <= set(v2["properties"])
    json.dumps(schema)  # serialisable for editors


@given(spec_documents())
def test_yaml_round_trip_keeps_the_spec_and_its_hash(document: dict) -> None:
    spec = spec_from_data(document)
    again = parse_spec(yaml.safe_dump(spec.model_dump(mode="json", by_alias=True)))
    assert again == spec
    assert again.sha256() == spec.sha256()
