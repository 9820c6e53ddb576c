"""The command line: exit codes, traces, exports, and a light import footprint."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from deepguard.cli import EXIT_INVALID, EXIT_OK, EXIT_VIOLATED, install_hint, main
from deepguard.proofs import CATALOGUE

ROOT = Path(__file__).resolve().parents[1]
PAPER = str(ROOT / "specs" / "deepguard.yaml")
BROKEN = str(ROOT / "examples" / "specs" / "broken-keeps-throttle.yaml")
MALFORMED = str(ROOT / "examples" / "specs" / "malformed.yaml")


def test_check_proves_the_paper_spec(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    cert = tmp_path / "cert.json"
    assert main(["check", PAPER, "--certificate", str(cert)]) == EXIT_OK
    out = capsys.readouterr().out
    n = len(CATALOGUE)  # every property of the catalogue, each on its own line
    assert out.count("\nproved ") == n and f"all {n} properties proved" in out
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


@pytest.mark.parametrize(
    "script", ["write_a_spec.py", "check_a_spec.py", "plain_loop.py", "multi_signal_loop.py"]
)
def test_examples_run(script: str) -> None:
    done = subprocess.run(
        [sys.executable, str(ROOT / "examples" / script)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip()


# --------------------------------------------------------------------------- a core install

#: What a core install (``pip install deepguard-rt``, no extra) lacks.
NOT_INSTALLED = ("numpy", "torch", "gymnasium", "tqdm")

_CORE_PROCESS = """
import sys

class NotInstalled:  # an import hook: these packages are missing, as on a core install
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in {blocked!r}:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None

sys.meta_path.insert(0, NotInstalled())
from deepguard.cli import main
code = main(sys.argv[1:])
assert not {{m for m in {blocked!r} if m in sys.modules}}, "a missing package was imported"
sys.exit(code)
"""


def _on_core_install(*argv: str) -> subprocess.CompletedProcess[str]:
    code = _CORE_PROCESS.format(blocked=NOT_INSTALLED)
    return subprocess.run(
        [sys.executable, "-c", code, *argv], capture_output=True, text=True, timeout=120
    )


def test_core_install_lists_the_extras_commands_with_the_extra_they_need() -> None:
    done = _on_core_install("--help")
    assert done.returncode == EXIT_OK, done.stderr
    listing = " ".join(done.stdout.split())  # argparse wraps long help lines
    for command in ("check", "compile", "schema", "mutate"):
        assert f" {command} " in listing
    assert "drive one closed-loop run; writes a CSV log (needs the testbed extra)" in listing
    assert "(needs the monitors extra)" in listing


@pytest.mark.parametrize(
    "argv",
    [["check", PAPER], ["mutate", "--help"], ["mutate", PAPER, "--sample", "20", "--quiet"]],
)
def test_core_install_runs_the_formal_core(argv: list[str]) -> None:
    done = _on_core_install(*argv)
    assert done.returncode == EXIT_OK, done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize(
    ("argv", "extra"),
    [
        (["drive"], "testbed"),
        (["demo", "--quick"], "testbed"),
        (["evaluate", "--campaign", "full.yaml"], "testbed"),
        (["train-ads", "--model", "dave2"], "testbed"),
        (["monitor", "train", "frames.npz", "--out", "m"], "monitors"),
    ],
)
def test_core_install_names_the_extra_in_one_line(argv: list[str], extra: str) -> None:
    done = _on_core_install(*argv)
    assert done.returncode == EXIT_INVALID
    assert done.stdout == "" and len(done.stderr.splitlines()) == 1, done.stderr
    assert install_hint(extra) in done.stderr
    assert "deepguard-rt[" not in done.stderr  # not on the package index: no such command


def test_core_install_shows_a_commands_help_with_the_install_line() -> None:
    done = _on_core_install("drive", "--help")
    assert done.returncode == EXIT_OK, done.stderr
    text = " ".join(done.stdout.split())
    assert "--model" in text and "numpy, torch, tqdm, gymnasium not installed" in text
    assert install_hint("testbed") in text


# --------------------------------------------------------------------------- errors: one line, 2


def test_a_file_that_cannot_be_written_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "no-such-dir" / "automaton.dot"
    assert main(["compile", PAPER, "-o", str(out)]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and "No such file or directory" in err


def test_usage_errors_are_one_line_and_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    for argv in ([], ["check"], ["check", PAPER, "--bogus"], ["no-such-command"]):
        with pytest.raises(SystemExit) as stop:
            main(argv)
        assert stop.value.code == EXIT_INVALID
        assert len(capsys.readouterr().err.splitlines()) == 1, argv


def test_an_unexpected_exception_is_one_line_and_exit_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import deepguard.cli

    def boom(args: object) -> int:
        raise RuntimeError("boom\nsecond line")

    monkeypatch.setattr(deepguard.cli, "cmd_schema", boom)
    assert main(["schema"]) == EXIT_INVALID  # not 1: that would read as "property violated"
    assert capsys.readouterr().err == "error: unexpected RuntimeError: boom\n"


def test_a_missing_module_in_a_command_names_its_extra(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    import deepguard.cli

    def needs_torch(args: object) -> int:
        raise ModuleNotFoundError("No module named 'torch'", name="torch")

    monkeypatch.setattr(deepguard.cli, "cmd_schema", needs_torch)
    assert main(["schema"]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert err == f"error: torch is not installed: {install_hint('monitors')}\n"


def test_a_plugin_that_does_not_exist_is_skipped(monkeypatch: pytest.MonkeyPatch) -> None:
    import deepguard.cli

    monkeypatch.setattr(deepguard.cli, "PLUGINS", ("deepguard.no_such_plugin_cli",))
    assert main(["check", PAPER]) == EXIT_OK
