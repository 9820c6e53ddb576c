"""The facade CLI reaches the second verifier (SPIN) and the code generators."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from deepguard.cli import EXIT_INVALID, EXIT_OK, EXIT_VIOLATED, main
from deepguard.proofs.spin import spin_available

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "specs" / "deepguard.yaml")
needs_spin = pytest.mark.skipif(not spin_available(), reason="SPIN is not installed")


@needs_spin
def test_check_with_spin_proves_the_paper_spec(capsys) -> None:
    assert main(["check", PAPER, "--engine", "spin"]) == EXIT_OK
    assert "all 30 properties proved" in capsys.readouterr().out


@needs_spin
def test_check_with_spin_rejects_a_broken_spec_with_a_trace(capsys) -> None:
    broken = str(ROOT / "examples" / "specs" / "broken-never-hands-over.yaml")
    assert main(["check", broken, "--engine", "spin"]) == EXIT_VIOLATED
    out = capsys.readouterr().out
    assert "VIOLATED  safe_disengagement" in out and "trace: NOMINAL" in out


def test_compile_c_writes_a_pedantic_clean_header_and_source(tmp_path: Path, capsys) -> None:
    assert main(["compile", PAPER, "--format", "c", "--out", str(tmp_path)]) == EXIT_OK
    source = tmp_path / "deepguard_guard.c"
    assert source.is_file() and (tmp_path / "deepguard_guard.h").is_file()
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c"]
    subprocess.run([cc, *flags, str(source), "-o", str(tmp_path / "g.o")], check=True)


def test_compile_c_without_out_is_one_line_exit_2(capsys) -> None:
    assert main(["compile", PAPER, "--format", "c"]) == EXIT_INVALID
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--out" in err[0]


def test_compile_promela_writes_the_model(tmp_path: Path) -> None:
    assert main(["compile", PAPER, "--format", "promela", "--out", str(tmp_path)]) == EXIT_OK
    text = (tmp_path / "model.pml").read_text()
    assert "never" in text and "proctype" in text


@needs_spin
def test_check_with_spin_rejects_the_broken_v2_spec(capsys) -> None:
    broken = str(ROOT / "examples" / "specs" / "broken-v2-speed-alone.yaml")
    assert main(["check", broken, "--engine", "spin"]) == EXIT_VIOLATED
    out = capsys.readouterr().out
    assert "VIOLATED  transparency" in out and "novelty=N speed>15" in out


def test_compile_c_for_a_two_signal_spec(tmp_path: Path) -> None:
    spec = str(ROOT / "examples" / "specs" / "v2-two-signals.yaml")
    assert main(["compile", spec, "--format", "c", "--out", str(tmp_path)]) == EXIT_OK
    header = (tmp_path / "deepguard_guard.h").read_text()
    assert "#define DG_N_SIGNALS 2" in header and "#define DG_SPEC_VERSION 2" in header
