"""Bad-input table (docs/bad-input.md), spec and CLI rows without a test elsewhere: Python YAML
tags are refused unbuilt, NaN bands are load errors, `mutate --sample 0|-5` is one line."""

from __future__ import annotations

from pathlib import Path

import pytest

from deepguard.cli import EXIT_INVALID, main
from deepguard.specs import SpecError, load_spec, parse_spec, shipped_spec_path

PAPER = shipped_spec_path("deepguard").read_text()
CALIBRATED = shipped_spec_path("deepguard-calibrated").read_text()


def _line_of(text: str, needle: str) -> int:
    return next(i for i, row in enumerate(text.splitlines(), 1) if needle in row)


# the payloads touch {marker}: the test fails if PyYAML's unsafe constructors ever run one
PYTHON_TAGS = [
    "name: !!python/object/apply:os.system ['touch {marker}']\n",
    "name: !!python/object/apply:pathlib.Path.touch\n"
    "  [!!python/object/apply:pathlib.Path ['{marker}']]\n",
    "!!python/object/new:pathlib.Path ['{marker}']\n",
    "!!python/object:builtins.dict {{}}\n",
    "name: !!python/name:os.system\n",
    "name: !!python/module:os\n",
]  # fmt: skip


@pytest.mark.parametrize("template", PYTHON_TAGS)
def test_python_yaml_tags_are_refused_and_never_run(template: str, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"
    text = template.format(marker=marker)
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="tag.yaml")
    assert str(info.value).startswith("tag.yaml:1:")
    assert "could not determine a constructor for the tag" in str(info.value)
    path = tmp_path / "tag.yaml"
    path.write_text(text)
    with pytest.raises(SpecError):
        load_spec(path)
    assert not marker.exists()


def test_a_python_tag_inside_the_paper_spec_names_its_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    marker = tmp_path / "pwned"
    text = PAPER.replace("  fps: 50", f"  fps: !!python/object/apply:os.system ['touch {marker}']")
    path = tmp_path / "spec.yaml"
    path.write_text(text)
    assert main(["check", str(path)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"spec.yaml:{_line_of(text, 'fps:')}:" in err and "constructor" in err
    assert not marker.exists()


@pytest.mark.parametrize(
    ("text", "field"),
    [
        (PAPER.replace("  B1: 0.05", "  B1: .nan"), "bands.B1"),
        (PAPER.replace("  B2: 0.059", "  B2: .NaN"), "bands.B2"),
        (PAPER.replace("  B3: 0.069", "  B3: .NAN"), "bands.B3"),
        (PAPER.replace("  warn: 0.055", "  warn: .nan"), "bands.warn"),
        (PAPER.replace("  B1: 0.05", "  B1: -.inf"), "bands.B1"),
        (CALIBRATED.replace("  B2: 0.01", "  B2: .nan"), "bands.B2"),
    ],
)
def test_nan_bands_are_load_errors_naming_field_and_line(text: str, field: str) -> None:
    """A NaN cut point compares false with every score: it would silently disable a band."""
    with pytest.raises(SpecError) as info:
        parse_spec(text, source="nan.yaml")
    err = info.value
    assert err.field == field and "finite" in str(err)
    assert err.line == _line_of(text, f"{field.split('.')[1]}: ")


@pytest.mark.parametrize("sample", ["0", "-5"])
def test_mutate_with_an_empty_or_negative_sample_is_one_line_and_exit_2(
    sample: str, capsys: pytest.CaptureFixture[str]
) -> None:
    paper = str(shipped_spec_path("deepguard"))
    assert main(["mutate", paper, "--sample", sample, "--quiet"]) == EXIT_INVALID
    captured = capsys.readouterr()
    assert captured.err == f"error: the mutant sample must be a positive integer, got {sample}\n"
    assert "mutation score" not in captured.out
