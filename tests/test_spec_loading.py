"""Hardened spec loading (issue 10 §1 and §4): hostile or broken input ends in a SpecError that
names the field and the line, never in a hang, a crash, a quadratic wait or a silent surprise."""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

import pytest
import yaml
from hypothesis import given
from hypothesis import strategies as st

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import (
    GuardSpec,
    SpecError,
    load_spec,
    parse_spec,
    shipped_spec_path,
)
from deepguard.specs.yaml_documents import MAX_DEPTH, MAX_NODES, MAX_SPEC_BYTES

PAPER = shipped_spec_path("deepguard").read_text()


def _line_of(text: str, needle: str, occurrence: int = 1) -> int:
    rows = [i for i, row in enumerate(text.splitlines(), 1) if needle in row]
    return rows[occurrence - 1]


# -- duplicate keys -----------------------------------------------------------------------


def test_a_duplicate_key_is_an_error_naming_both_lines() -> None:
    text = PAPER.replace("  fps: 50", "  fps: 50\n  fault_band: N")
    first, again = _line_of(text, "fault_band"), _line_of(text, "fault_band", 2)
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="dup.yaml")
    err = info.value
    assert (err.field, err.line) == ("timing.fault_band", again)
    assert f"first at line {first}, again at line {again}" in str(err)
    assert str(err).startswith(f"dup.yaml:{again}:")


def test_duplicates_in_flow_mappings_and_at_the_top_are_all_reported() -> None:
    text = PAPER + "name: other\n"
    text = text.replace(
        "{max_throttle: 0.05, min_brake: 0.0}", "{max_throttle: 0.05, max_throttle: 1}"
    )
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    fields = [e.field for e in info.value.errors]
    assert fields == ["actions.speed_reduction.max_throttle", "name"]


def test_merge_keys_are_not_duplicates() -> None:
    text = PAPER.replace(
        "actions:\n  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}",
        "actions:\n  speed_reduction: &sr {max_throttle: 0.05, min_brake: 0.0}",
    ).replace(
        "  emergency_brake: {max_throttle: 0.0, min_brake: 0.8}",
        "  emergency_brake: {<<: *sr, max_throttle: 0.0, min_brake: 0.8}",
    )
    assert load_spec(text) == load_spec(shipped_spec_path("deepguard"))


def test_equal_keys_written_differently_are_duplicates() -> None:
    with pytest.raises(SpecError, match="duplicate key"):
        parse_spec("name: x\nrequirements: {1: a, 0x1: b}\n")


# -- values the enforcer cannot use --------------------------------------------------------


@pytest.mark.parametrize(
    ("edit", "field", "needle"),
    [
        (("  B3: 0.069", "  B3: .inf"), "bands.B3", "finite"),
        (("stop_speed: 0.5", "stop_speed: .inf"), "timing.stop_speed", "finite"),
        (("stop_speed: 0.5", "stop_speed: .nan"), "timing.stop_speed", "finite"),
        (("fps: 50", "fps: .inf"), "timing.fps", "finite"),
        (
            ("max_cross_track_error: 3.0", "max_cross_track_error: .inf"),
            "requirements.SR1.max_cross_track_error",
            "finite",
        ),
        (("recover_after: 25", "recover_after: true"), "timing.recover_after", "integer"),
        (("warning_after: 5", "warning_after: 5.0"), "timing.warning_after", "integer"),
        (
            ("max_wheels_off_road: 3", "max_wheels_off_road: false"),
            "requirements.SR2.max_wheels_off_road",
            "integer",
        ),
        (("  B1: 0.05", "  B1: true"), "bands.B1", "number"),
        (("spec_version: 1", "spec_version: true"), "spec_version", "integer 1"),
        (("recover_after: 25", "recover_after: 2001"), "timing.recover_after", "less than"),
        (("warning_after: 5", "warning_after: 501"), "timing.warning_after", "less than"),
    ],
)
def test_unusable_values_are_refused_at_load_time_with_field_and_line(
    edit: tuple[str, str], field: str, needle: str
) -> None:
    text = PAPER.replace(*edit, 1)
    assert text != PAPER
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="paper.yaml")
    err = info.value
    assert (err.field, err.line) == (field, _line_of(text, edit[1].strip())), str(err)
    assert needle in str(err)


def test_an_infinite_band_never_reaches_the_enforcer() -> None:
    # before issue 10: `check` proved it and building the Enforcer raised a raw pydantic error
    with pytest.raises(SpecError):
        spec = parse_spec(PAPER.replace("  B3: 0.069", "  B3: .inf"))
        Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())


def test_override_flags_are_strict_booleans() -> None:
    text = PAPER + "overrides:\n  - {from: L3, band: N, stopped: 1, to: L3}\n"
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    assert info.value.field == "overrides.0.stopped"
    assert info.value.line == len(text.splitlines())


# -- files: kinds, sizes, encodings, paths ---------------------------------------------------


def _finishes(call, seconds: float = 10.0) -> BaseException | None:
    """Run ``call`` in a thread; fail if it is still running after ``seconds``."""
    outcome: list[BaseException | None] = []

    def run() -> None:
        try:
            call()
            outcome.append(None)
        except BaseException as exc:  # noqa: BLE001 - handed back to the test
            outcome.append(exc)

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    thread.join(seconds)
    assert not thread.is_alive(), "loading hung"
    return outcome[0]


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_a_fifo_is_refused_without_waiting_for_a_writer(tmp_path: Path) -> None:
    fifo = tmp_path / "spec.yaml"
    os.mkfifo(fifo)
    error = _finishes(lambda: load_spec(fifo))
    assert isinstance(error, SpecError) and "a FIFO" in str(error)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="needs /dev/zero")
def test_a_device_is_refused_without_reading_it() -> None:
    error = _finishes(lambda: load_spec("/dev/zero"))
    assert isinstance(error, SpecError) and "character device" in str(error)


def test_a_directory_is_refused(tmp_path: Path) -> None:
    with pytest.raises(SpecError, match="a directory"):
        load_spec(tmp_path)


def test_a_file_over_the_size_cap_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "big.yaml"
    path.write_text(PAPER + "#" * MAX_SPEC_BYTES)
    with pytest.raises(SpecError, match="byte limit"):
        load_spec(path)
    with pytest.raises(SpecError, match="byte limit"):
        parse_spec(PAPER + "#" * MAX_SPEC_BYTES)


def test_non_utf8_bytes_name_the_byte_offset(tmp_path: Path) -> None:
    data = PAPER.encode().replace(b"deepguard-paper", b"deepguard-pap\xffer")
    path = tmp_path / "latin.yaml"
    path.write_bytes(data)
    with pytest.raises(SpecError) as info:
        load_spec(path)
    offset = data.index(b"\xff")
    assert f"byte 0xff at byte offset {offset}" in str(info.value)
    assert info.value.line == data[:offset].count(b"\n") + 1
    with pytest.raises(SpecError, match=f"offset {offset}"):
        load_spec(data)


def test_bytes_are_a_document() -> None:
    assert load_spec(PAPER.encode()) == load_spec(shipped_spec_path("deepguard"))


def test_a_path_without_a_yaml_suffix_is_a_path(tmp_path: Path, monkeypatch) -> None:
    plain = tmp_path / "my-guard"
    plain.write_text(PAPER)
    assert load_spec(str(plain)).name == "deepguard-paper"
    monkeypatch.chdir(tmp_path)
    assert load_spec("my-guard").name == "deepguard-paper"
    with pytest.raises(SpecError, match="cannot read spec file") as info:
        load_spec("specs/missing-guard")
    assert info.value.source == "specs/missing-guard"


def test_one_line_yaml_is_text_not_a_path() -> None:
    with pytest.raises(SpecError, match="missing required field"):
        load_spec("name: x")
    with pytest.raises(SpecError, match="missing required field"):
        load_spec("{name: x}")


# -- shape limits ----------------------------------------------------------------------------


def test_deep_nesting_is_refused_not_a_recursion_error() -> None:
    with pytest.raises(SpecError, match=f"deeper than {MAX_DEPTH}") as info:
        parse_spec("name: " + "[" * 5000 + "]" * 5000)
    assert info.value.line == 1


def test_many_keys_are_refused_quickly() -> None:
    text = PAPER + "".join(f"k{i}: 0\n" for i in range(60_000))
    start = time.perf_counter()
    with pytest.raises(SpecError, match=f"more than {MAX_NODES:,} nodes"):
        parse_spec(text)
    assert time.perf_counter() - start < 10  # was 115 s (quadratic)


def test_thousands_of_unknown_keys_are_reported_in_linear_time() -> None:
    text = PAPER + "".join(f"unknown_{i}: {i}\n" for i in range(5_000))
    start = time.perf_counter()
    with pytest.raises(SpecError) as info:
        parse_spec(text)
    assert time.perf_counter() - start < 10
    errors = info.value.errors
    assert errors[0].field == "unknown_0" and errors[0].line == _line_of(text, "unknown_0:")
    assert errors[-1].message == "... and 4900 more problems"


def test_alias_bombs_and_self_references_are_refused() -> None:
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n"
    for level in "bcdefgh":
        previous = chr(ord(level) - 1)
        bomb += f"{level}: &{level} [" + ", ".join([f"*{previous}"] * 10) + "]\n"
    with pytest.raises(SpecError, match="aliases expanded"):
        parse_spec(bomb)
    with pytest.raises(SpecError, match="refers to its own anchor"):
        parse_spec("name: &n [*n]\n")


def test_anchors_within_the_limits_still_work() -> None:
    actions = "[self_healing, lane_departure_warning, speed_reduction]"
    text = PAPER.replace(
        "    actions: [self_healing, lane_departure_warning, speed_reduction]\n",
        f"    actions: &l2 {actions}\n",
    )
    assert load_spec(text).levels[1].actions == tuple(yaml.safe_load(actions))


@pytest.mark.parametrize(
    "text",
    [
        "name: 2020-13-45\n",
        "name: " + "9" * 5000 + "\n",
        "name: !!float abc\n",
        "name: !!timestamp abc\n",
        "a: b\n---\nc: d\n",
    ],
)
def test_values_python_cannot_build_are_spec_errors(text: str) -> None:
    with pytest.raises(SpecError):
        parse_spec(text)


# -- fuzzing: only SpecError escapes ---------------------------------------------------------

YAMLISH = st.text(alphabet=list("ab:-[]{},&*!|>'\"#\n ?.0129\t%@`~\\") + ["\x00", "é", "\ufeff"])


def _only_spec_errors(load, document) -> None:
    try:
        spec = load(document)
    except SpecError as err:
        assert err.errors and all(isinstance(e, SpecError) for e in err.errors)
        str(err)
    else:
        assert isinstance(spec, GuardSpec)


@given(st.text())
def test_arbitrary_text_raises_only_spec_errors(text: str) -> None:
    _only_spec_errors(parse_spec, text)


@given(YAMLISH)
def test_yaml_like_text_raises_only_spec_errors(text: str) -> None:
    _only_spec_errors(parse_spec, text)


@given(st.binary())
def test_arbitrary_bytes_raise_only_spec_errors(data: bytes) -> None:
    _only_spec_errors(load_spec, data)


@given(st.integers(0, len(PAPER)), st.integers(0, 40), YAMLISH)
def test_damaged_paper_specs_raise_only_spec_errors(at: int, cut: int, insert: str) -> None:
    _only_spec_errors(parse_spec, PAPER[:at] + insert + PAPER[at + cut :])
