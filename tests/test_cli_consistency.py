"""Issue 24, items 3-6: the command line reads specs and campaigns the same way everywhere,
reports every problem of a spec, words its proofs in the spec's own terms, prints install
lines that work, and says what it is doing without noise."""

from __future__ import annotations

import re
import subprocess
import sys
import warnings
from pathlib import Path

import pytest

from deepguard.cli import EXIT_INVALID, EXIT_OK, build_parser, install_hint, main
from deepguard.proofs import CATALOGUE
from deepguard.specs import SpecError, load_spec

ROOT = Path(__file__).resolve().parents[1]

TWO_BAD_TRIGGERS = """\
spec_version: 2
name: two-bad
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.06}}
levels:
  - name: warn
    trigger: "novelty >= B7"
    protects: [SR1]
    actions: [lane_departure_warning]
  - name: stop
    trigger: "speed >= B2"
    protects: [SR1]
    actions: [emergency_brake, safe_disengagement]
"""


# --------------------------------------------------------------------------- item 3
@pytest.mark.parametrize(
    ("argv", "shows"),
    [
        (["check", "deepguard-aware"], "spec deepguard-aware "),
        (["compile", "deepguard-aware", "--format", "json"], '"deepguard-aware"'),
        (["mutate", "deepguard-aware", "--sample", "3", "--quiet"], "mutation score: 1.0000"),
    ],
)
def test_shipped_names_are_specs_wherever_the_command_runs(
    argv: list[str], shows: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    (tmp_path / "deepguard-aware").mkdir()  # a folder of that name does not hide the spec
    monkeypatch.chdir(tmp_path)
    assert main(argv) == EXIT_OK
    assert shows in capsys.readouterr().out


def test_check_deepguard_from_the_repository_root(monkeypatch, capsys) -> None:
    monkeypatch.chdir(ROOT)  # where `deepguard` is the package's folder
    assert main(["check", "deepguard"]) == EXIT_OK
    assert capsys.readouterr().out.startswith("spec deepguard-paper ")


def test_a_missing_spec_file_names_the_shipped_specs(tmp_path: Path, capsys) -> None:
    assert main(["check", str(tmp_path / "mine.yaml")]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "cannot read spec file" in err and "deepguard-aware" in err


@pytest.mark.parametrize("form", [["CAMPAIGN"], ["--campaign", "CAMPAIGN"]])
def test_evaluate_takes_the_campaign_as_argument_or_option(
    form: list[str], tmp_path: Path, capsys
) -> None:
    pytest.importorskip("gymnasium")  # the testbed extra
    campaign = tmp_path / "c.yaml"
    campaign.write_text("name: c\nads: [no-such-ads]\n")
    argv = ["evaluate", *(str(campaign) if a == "CAMPAIGN" else a for a in form)]
    assert main(argv) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "c.yaml" in err and "ads" in err and len(err.splitlines()) == 1


def test_evaluate_refuses_two_different_campaigns_or_none(capsys) -> None:
    pytest.importorskip("gymnasium")
    assert main(["evaluate", "a.yaml", "--campaign", "b.yaml"]) == EXIT_INVALID
    assert "two campaigns" in capsys.readouterr().err
    assert main(["evaluate"]) == EXIT_INVALID
    assert "deepguard evaluate CAMPAIGN.yaml" in capsys.readouterr().err


def test_the_docs_evaluate_line_parses() -> None:
    pytest.importorskip("gymnasium")
    text = (ROOT / "docs" / "evaluation.md").read_text()
    assert "deepguard evaluate CAMPAIGN.yaml" in text
    args = build_parser().parse_args(["evaluate", "CAMPAIGN.yaml"])
    assert args.campaign_file == "CAMPAIGN.yaml"


def test_a_spec_with_two_bad_triggers_reports_both_with_field_and_line(
    tmp_path: Path, capsys
) -> None:
    with pytest.raises(SpecError) as info:
        load_spec(TWO_BAD_TRIGGERS)
    assert [(e.field, e.line) for e in info.value.errors] == [
        ("levels.0.trigger", 9),
        ("levels.1.trigger", 13),
    ]
    path = tmp_path / "two.yaml"
    path.write_text(TWO_BAD_TRIGGERS)
    assert main(["check", str(path)]) == EXIT_INVALID
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 2
    assert err[0].startswith(f"invalid spec: {path}:9:") and "levels.0.trigger" in err[0]
    assert err[1].startswith(f"invalid spec: {path}:13:") and "levels.1.trigger" in err[1]


def test_independent_problems_of_a_spec_are_all_reported() -> None:
    text = TWO_BAD_TRIGGERS.replace("[lane_departure_warning]", "[lane_departure_warning, fly]")
    text += "fault_level: nowhere\n"
    with pytest.raises(SpecError) as info:
        load_spec(text)
    fields = {e.field for e in info.value.errors}
    assert {"levels.0.actions.1", "fault_level", "levels.0.trigger", "levels.1.trigger"} <= fields


def test_check_words_a_v2_spec_in_its_own_levels_and_bands(capsys) -> None:
    assert main(["check", "deepguard-aware"]) == EXIT_OK
    lines = capsys.readouterr().out.splitlines()
    assert (
        lines[1]
        == "levels caution < ease < slow < stop; bands novelty N < B1 < B2, cte N < B1 < B2 < B3"
    )
    proved = [line for line in lines if line.startswith("proved ")]
    assert len(proved) == len(CATALOGUE)
    text = "\n".join(proved)
    for v1_term in ("L1", "L2", "L3", "level-3", "B1+", "band B3", "a B3"):
        assert v1_term not in text, v1_term
    assert "actions(caution) ⊆ actions(ease) ⊆ actions(slow) ⊆ actions(stop)" in text
    assert "stop is left only towards DISENGAGED or MANUAL" in text
    assert "cte at B3" in text  # the decisive signal at its own top band


def test_check_of_a_v1_spec_keeps_the_catalogue_statements(capsys) -> None:
    assert main(["check", "deepguard"]) == EXIT_OK
    proved = [line for line in capsys.readouterr().out.splitlines() if line.startswith("proved")]
    for line, prop in zip(proved, CATALOGUE, strict=True):
        assert line.endswith(prop.statement), prop.id


# --------------------------------------------------------------------------- item 4
def _pretend_missing(monkeypatch: pytest.MonkeyPatch, extra: str, modules: tuple[str, ...]):
    import deepguard.cli

    real = deepguard.cli.missing_modules
    monkeypatch.setattr(
        deepguard.cli, "missing_modules", lambda e: modules if e == extra else real(e)
    )


UDACITY_ONLY = ("socketio", "engineio", "eventlet", "websocket")


def test_an_install_hint_is_a_command_that_works_here() -> None:
    hint = install_hint("udacity")
    assert "deepguard-rt[" not in hint  # the distribution is not on the package index
    assert hint == 'pip install -e ".[udacity]"' or hint.startswith("pip install")


def test_a_missing_extra_names_every_missing_module(monkeypatch, capsys) -> None:
    _pretend_missing(monkeypatch, "udacity", UDACITY_ONLY)
    argv = ["serve", "udacity", "--ads", "a", "--monitor", "m", "--spec", "deepguard"]
    assert main(argv) == EXIT_INVALID
    err = capsys.readouterr().err
    assert err == (
        "deepguard serve udacity: needs the udacity extra (socketio, engineio, eventlet, "
        f"websocket not installed): {install_hint('udacity')}\n"
    )


@pytest.mark.parametrize("argv", [["serve", "udacity", "--help"], ["train-udacity", "--help"]])
def test_help_works_without_the_extra(argv: list[str], monkeypatch, capsys) -> None:
    _pretend_missing(monkeypatch, "udacity", UDACITY_ONLY)
    with pytest.raises(SystemExit) as stop:
        main(argv)
    assert stop.value.code == EXIT_OK
    out = " ".join(capsys.readouterr().out.split())
    assert "--data" in out or "--ads" in out
    if argv[0] == "serve":
        assert install_hint("udacity") in out


def test_training_on_a_recording_needs_no_socketio(monkeypatch, capsys) -> None:
    _pretend_missing(monkeypatch, "udacity", UDACITY_ONLY)
    assert main(["train-udacity", "--data", "nowhere", "--out", "x"]) == EXIT_INVALID
    err = capsys.readouterr().err
    assert "needs the udacity extra" not in err  # it ran: the folder is what is missing
    assert "nowhere" in err


# --------------------------------------------------------------------------- item 5
def test_gamma_fit_warnings_are_summed_up_once(capsys) -> None:
    from deepguard.monitors.errors import GammaFitWarning
    from deepguard.testbed.campaign_progress import gamma_fit_summary

    with warnings.catch_warnings(record=True) as others:
        warnings.simplefilter("always")
        with gamma_fit_summary():
            for d in (0.11, 0.25, 0.13):
                warnings.warn(
                    f"the Gamma fits the 400 nominal errors poorly (KS statistic {d:.3f} > 0.1, "
                    "p = 1e-06): the false-alarm rates are approximate",
                    GammaFitWarning,
                    stacklevel=1,
                )
            warnings.warn("something else", UserWarning, stacklevel=1)
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("note: 3 Gamma calibrations fit their nominal")
    assert "KS statistic 0.110-0.250" in err[0] and "What it means for the figures" in err[0]
    assert [str(w.message) for w in others] == ["something else"]  # passed on as it came


def test_replay_imports_socketio_without_eventlets_notice() -> None:
    pytest.importorskip("socketio")
    code = "from deepguard.testbed.udacity.replay import SimulatorReplay; SimulatorReplay(1)"
    done = subprocess.run(
        [sys.executable, "-W", "always", "-c", code], capture_output=True, text=True, timeout=60
    )
    assert done.returncode == 0, done.stderr
    assert "Eventlet is deprecated" not in done.stderr


def test_log_summarize_counts_runs_and_places_escalations(tmp_path: Path, capsys) -> None:
    from deepguard.enforcer import AuditLog, Enforcer, compile_spec
    from deepguard.specs import Verdict, shipped_spec_path

    path = tmp_path / "audit.jsonl"
    audit = AuditLog.open(path)
    enforcer = Enforcer(compile_spec(load_spec(shipped_spec_path())), audit=audit)
    for _ in range(7):  # seven simulator connections: a reset each, a B3 at the first frame
        enforcer.reset()
        enforcer.step(Verdict(zone=4, score=1.0, error=1.0), (0.0, 0.5, 0.0), 10.0)
    audit.close()
    assert main(["log", "summarize", str(path)]) == EXIT_OK
    text = capsys.readouterr().out
    assert "in 1 session(s) and 7 runs" in text
    first = re.search(r"first: run (\d+), step 0", text)
    last = re.search(r"last: run (\d+), step 0", text)
    assert first and last and (first.group(1), last.group(1)) == ("1", "7")


def test_the_bridge_logs_a_faulted_telemetry_by_its_problem(caplog) -> None:
    from deepguard.enforcer import Enforcer, compile_spec
    from deepguard.specs import shipped_spec_path
    from deepguard.testbed.udacity.bridge import UdacityBridge

    class Idle:
        name, frame_shape = "idle", (160, 320, 3)

        def reset(self) -> None:
            pass

    bridge = UdacityBridge(Idle(), Idle(), Enforcer(compile_spec(load_spec(shipped_spec_path()))))
    bridge.connect()
    with caplog.at_level("WARNING", logger="deepguard.udacity"):
        bridge.process({"speed": "3.0", "image": "%%%"})
    (message,) = [r.getMessage() for r in caplog.records]
    assert message.startswith("frame 0: faulted telemetry (image is not valid base64): ")
    assert "answered fail-safe, L3 (throttle<=0, brake>=0.8" in message
    assert "malformed command" not in message and "band N" not in message


# --------------------------------------------------------------------------- item 6
@pytest.mark.parametrize("doc", ["signals.md", "udacity.md", "evaluation.md"])
def test_the_scripts_the_docs_cite_are_in_the_repository(doc: str) -> None:
    text = (ROOT / "docs" / doc).read_text()
    cited = set(re.findall(r"`(?:python |\.venv/bin/python )?((?:/|[\w.-]+/)[\w./-]*\.py)", text))
    missing = sorted(c for c in cited if not (ROOT / c).is_file())
    assert not missing, missing


def test_the_udacity_doc_shows_a_recording_without_the_simulator() -> None:
    text = (ROOT / "docs" / "udacity.md").read_text()
    assert "### 1.1 A recording without the simulator" in text
    assert ">>> folder = write_recording(" in text  # run by the docs' doctests
