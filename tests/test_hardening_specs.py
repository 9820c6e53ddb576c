"""Spec hardening (issue 20, item 8): two ``<<`` merge keys, a band named ``fault``, a speed cut
or speed-limit target below ``stop_speed`` are load errors naming the field and line."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepguard.specs import SpecError, load_spec, shipped_spec_path

ROOT = Path(__file__).resolve().parents[1]
PAPER = shipped_spec_path("deepguard").read_text()
SPEED = (ROOT / "examples/specs/v2-speed-dependent.yaml").read_text()
TWO = (ROOT / "examples/specs/v2-two-signals.yaml").read_text()


def test_two_merge_keys_in_one_mapping_are_refused_naming_both_lines() -> None:
    text = PAPER.replace(
        "actions:\n  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}",
        "actions:\n  speed_reduction: &a {max_throttle: 0.05, min_brake: 0.0}\n"
        "  emergency_brake:\n    <<: *a\n    <<: {max_throttle: 0.0, min_brake: 0.8}",
    ).replace("  emergency_brake: {max_throttle: 0.0, min_brake: 0.8}\n", "")
    with pytest.raises(SpecError, match=r"two '<<' merge keys.*first at line 48.*line 49") as info:
        load_spec(text)
    assert info.value.line == 49


def test_one_merge_key_with_a_list_still_loads() -> None:
    text = PAPER.replace(
        "actions:\n  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}",
        "actions:\n  speed_reduction: &a {max_throttle: 0.05, min_brake: 0.0}",
    ).replace(
        "  emergency_brake: {max_throttle: 0.0, min_brake: 0.8}",
        "  emergency_brake: {<<: [*a], max_throttle: 0.0, min_brake: 0.8}",
    )
    assert load_spec(text) == load_spec(shipped_spec_path("deepguard"))


def test_a_duplicate_key_inside_a_merged_mapping_is_refused() -> None:
    text = PAPER.replace(
        "  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}",
        "  speed_reduction: {<<: {max_throttle: 0.05, max_throttle: 0.5}, min_brake: 0.0}",
    )
    with pytest.raises(SpecError, match="duplicate key 'max_throttle'"):
        load_spec(text)


def test_a_band_named_fault_is_refused_naming_the_field() -> None:
    with pytest.raises(SpecError, match="'fault' names a faulted signal") as info:
        load_spec(TWO.replace("B3: 0.6}", "fault: 0.6}"))
    assert info.value.loc == ("signals", "uncertainty", "cuts", "fault")
    assert info.value.line is not None


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("speed_cuts: [15.0]", "speed_cuts: [0.2, 15.0]", ("vehicle", "speed_cuts", 0)),
        ("target: 10.0", "target: 0.3", ("actions", "slow_to_10", "speed_limit", "target")),
    ],
    ids=["speed cut", "speed-limit target"],
)
def test_a_speed_below_stop_speed_is_refused_naming_the_field(
    old: str, new: str, field: tuple
) -> None:
    with pytest.raises(SpecError, match=r"below vehicle\.stop_speed \(0\.5 m/s\)") as info:
        load_spec(SPEED.replace(old, new))
    assert info.value.loc == field and info.value.line is not None


def test_a_speed_at_stop_speed_still_loads() -> None:
    assert load_spec(SPEED.replace("speed_cuts: [15.0]", "speed_cuts: [0.5, 15.0]"))
