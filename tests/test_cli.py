"""The command line: exit codes, traces, exports, and a light import footprint."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deepguard.cli import EXIT_INVALID, EXIT_OK, EXIT_VIOLATED, main

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "specs" / "deepguard.yaml")
BROKEN = str(ROOT / "examples" / "specs" / "broken-keeps-throttle.yaml")
MALFORMED = str(ROOT / "examples" / "specs" / "malformed.yaml")


def test_check_proves_the_paper_spec(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cert = tmp_path / "cert.json"
    assert main(["check", PAPER, "--certificate", str(cert)]) == EXIT_OK
    out = capsys.readouterr().out
    assert out.count("\nproved ") == 11 and "all 11 properties proved" in out
    assert json.loads(cert.read_text())["result"] == "proved"


def test_check_of_a_broken_spec_exits_1_with_a_trace(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["check", BROKEN]) == EXIT_VIOLATED
    out = capsys.readouterr().out
    assert "VIOLATED  same_step_reaction" in out
    assert "trace: NOMINAL --" in out


def test_check_of_a_malformed_spec_exits_2_naming_fields_and_lines(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert main(["check", MALFORMED]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "malformed.yaml:7:3: bands.B2: bands out of order" in err
    assert "malformed.yaml:16:3: timing.recover_after" in err
    assert "malformed.yaml:17:3: timing.brake_delay: unknown field" in err


@pytest.mark.parametrize("fmt", ["dot", "json", "mermaid"])
def test_compile_writes_every_format(fmt: str, tmp_path: Path) -> None:
    out = tmp_path / f"automaton.{fmt}"
    assert main(["compile", PAPER, "--format", fmt, "-o", str(out)]) == EXIT_OK
    text = out.read_text()
    if fmt == "json":
        body = json.loads(text)
        assert len(body["transitions"]) == len(body["states"]) * len(body["alphabet"])
    elif fmt == "dot":
        assert text.startswith('digraph "deepguard-paper"') and '"L3" -> "DISENGAGED"' in text
    else:
        assert text.startswith("stateDiagram-v2") and "L3 --> DISENGAGED" in text


def test_schema_is_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["schema"]) == EXIT_OK
    assert json.loads(capsys.readouterr().out)["title"] == "Spec"


def test_mutate_reports_a_perfect_score_on_a_sample(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["mutate", PAPER, "--sample", "60", "--quiet"]) == EXIT_OK
    assert "mutation score: 1.0000; false alarms: 0" in capsys.readouterr().out


def test_console_entry_point_runs_as_a_module() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "deepguard", "check", BROKEN], capture_output=True, text=True
    )
    assert done.returncode == EXIT_VIOLATED and "VIOLATED" in done.stdout


def test_enforcer_and_facade_import_without_torch_or_gymnasium() -> None:
    code = (
        "import sys, deepguard, deepguard.enforcer, deepguard.specs, deepguard.proofs; "
        "deepguard.Enforcer; "
        "bad = [m for m in ('torch', 'gymnasium', 'matplotlib') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("script", ["write_a_spec.py", "check_a_spec.py", "plain_loop.py"])
def test_examples_run(script: str) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()
