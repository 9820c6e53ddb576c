"""Soundness of the formal core (issue 10 §1): the checker never certifies an unsafe guard.

The three classes of schema-valid but unsafe specs the issue found (MANUAL entered without a
takeover, a monitor fault treated as nominal, a stopped car never handed over) are rejected
with the right property and an executable shortest trace; the outcome-level check is confirmed
on the runtime enforcer itself; the shipped automata are pinned by their sha256.
"""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given, note
from hypothesis import strategies as st

from deepguard.cli import EXIT_OK, EXIT_VIOLATED, main
from deepguard.enforcer import Automaton, Enforcer, compile_spec
from deepguard.proofs import (
    CATALOGUE,
    PROPERTY_IDS,
    ProofError,
    check,
    make_certificate,
    run_mutation_campaign,
    violations,
)
from deepguard.proofs.strategies import spec_documents
from deepguard.specs import DeepGuardError, GuardSpec, SpecError, load_spec, spec_from_data

ROOT = Path(__file__).resolve().parents[1]
#: the catalogue before issue 10
OLD_CATALOGUE = {
    "transparency",
    "escalation_order",
    "no_deescalation_under_anomaly",
    "nested_actions",
    "restrictiveness",
    "same_step_reaction",
    "determinism_totality",
    "bounded_recovery",
    "handover_exit",
    "reachability",
    "no_deadlock",
}
BROKEN = sorted((ROOT / "examples" / "specs").glob("broken-*.yaml"))
#: properties whose violation has no trace: they judge the spec itself (issue 19 added four) or
#: which states and levels a fault-free run reaches at all
WITHOUT_TRACE = {
    "nested_actions",
    "levels_restrict",
    "absolute_floors",
    "dwell_floor",
    "measured_cuts",
    "reachability",
}

#: sha256 of the shipped specs and of their compiled automata, in the one model (issue 18: the
#: v1 automata before it had other hashes and are shown equivalent in test_v1_equivalence.py;
#: issue 19: the signals' roles joined the model and self-healing counts its calm steps, so
#: both hashes changed again)
SHIPPED = {
    "deepguard": (
        "b2e6a69ad4a99aea13c4bbe930ea296a56ba21a4c11065610357011c1b1641ee",
        "28aa2e2465a73f4950c8a5aaf9078da646306a89a87153735f0548a0219ca64e",
    ),
    "deepguard-calibrated": (
        "3840eeba001b9a61d6dc560d73d153ab55d66e57c593fb65f2a04fe54d15a3c7",
        "bde85693f1e4ba16eab93295de42338aa4c4094c5f672312277e4a1168f65823",
    ),
}


@pytest.mark.parametrize("name", sorted(SHIPPED))
def test_shipped_specs_and_automata_keep_their_sha256(name: str) -> None:
    spec = load_spec(ROOT / "specs" / f"{name}.yaml")
    automaton = compile_spec(spec)
    assert (spec.sha256(), automaton.sha256()) == SHIPPED[name]
    report = check(automaton)
    assert report.holds and report.warnings == ()


def _reference_sha256(automaton: Automaton) -> str:
    """The automaton hash as first defined: to_dict without spec hash and reasons."""
    body = automaton.to_dict()
    body.pop("spec_sha256")
    for transition in body["transitions"]:
        transition.pop("reason")
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()


@given(spec_documents())
def test_the_cached_automaton_hash_is_the_documented_one(document: dict) -> None:
    automaton = compile_spec(spec_from_data(document))
    assert automaton.sha256() == _reference_sha256(automaton)


# -- the hand-broken specs ----------------------------------------------------------------


def _declared_violation(path: Path) -> str:
    match = re.search(r"^# violates: (\w+)$", path.read_text(), re.MULTILINE)
    assert match, f"{path.name} must declare '# violates: <property>' in its header"
    return match.group(1)


def test_there_is_a_broken_spec_for_every_class_of_issue_10() -> None:
    declared = {_declared_violation(p) for p in BROKEN}
    issue_classes = {"manual_only_by_takeover", "fail_safe_fault", "safe_disengagement"}
    found_later = {"level_response", "takeover_honoured", "recovery_dwell", "bounded_healing"}
    assert issue_classes | found_later <= declared
    assert declared <= set(PROPERTY_IDS)


@pytest.mark.parametrize("path", BROKEN, ids=lambda p: p.stem)
def test_broken_example_exits_1_naming_its_property_with_a_trace(
    path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    expected = _declared_violation(path)
    assert main(["check", str(path)]) == EXIT_VIOLATED
    out = capsys.readouterr().out
    line = next(row for row in out.splitlines() if row.startswith(f"VIOLATED  {expected} "))
    trace_line = out.splitlines()[out.splitlines().index(line) + 1]
    if expected in WITHOUT_TRACE:  # a finding about the spec or the whole machine, not a run
        assert not trace_line.strip().startswith("trace:")
    else:
        assert trace_line.strip().startswith("trace: NOMINAL --")
    # the independent oracle agrees
    automaton = compile_spec(load_spec(path))
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    assert expected in violations(automaton, table.next_state, edits)


# -- counterexamples are real: replay them on the runtime enforcer -------------------------


def _replay(automaton: Automaton, trace: tuple) -> list:
    """Feed a trace's symbols to the runtime :class:`Enforcer` (throttle 0.9 asked each step)."""
    spec = automaton.spec
    by_text = {automaton.describe_symbol(i): sym for i, sym in enumerate(automaton.alphabet)}
    enforcer = Enforcer(automaton)
    decisions = []
    for step in trace:
        sym = by_text[step.symbol]
        speed = 0.0 if sym.stopped else spec.speed_cuts[sym.speed - 1] + 0.25
        verdicts = {
            name: None if faulted else zones[band]  # None: no verdict at all
            for name, zones, band, faulted in zip(
                automaton.signals, automaton.signal_zones, sym.bands, sym.faults
            )
        }
        decision = enforcer.step(verdicts, (0.0, 0.9, 0.0), speed, sym.human)
        assert (decision.state, decision.edit.describe()) == (step.target, step.edit)
        decisions.append(decision)
    return decisions


def test_manual_without_takeover_lets_b3_through_at_speed_and_is_rejected() -> None:
    automaton = compile_spec(load_spec(ROOT / "examples/specs/broken-manual-without-takeover.yaml"))
    enforcer = Enforcer(automaton)
    assert enforcer.step("B1", (0.0, 0.0, 0.0), speed=0.0).state == "MANUAL"
    passed = enforcer.step("B3", (0.0, 0.9, 0.0), speed=15.0)
    assert passed.command.throttle == 0.9  # what the old catalogue certified
    report = check(automaton)
    result = report.result("manual_only_by_takeover")
    assert not result.holds and len(result.trace) == 1
    assert not report.result("outcome_safety").holds


def test_fault_as_nominal_drives_on_and_walks_l2_back_and_is_rejected() -> None:
    automaton = compile_spec(load_spec(ROOT / "examples/specs/broken-fault-as-nominal.yaml"))
    enforcer = Enforcer(automaton)
    assert enforcer.step(math.nan, (0.0, 0.9, 0.0), speed=15.0).command.throttle == 0.9
    enforcer.step("B2", (0.0, 0.9, 0.0), speed=15.0)
    states = [enforcer.step(None, (0.0, 0.9, 0.0), speed=15.0).state for _ in range(10)]
    assert states[-1] == "NOMINAL"
    result = check(automaton).result("fail_safe_fault")
    assert not result.holds
    assert [s.symbol for s in result.trace] == ["novelty=fault"]


def test_never_handing_over_keeps_the_car_in_l3_and_is_rejected() -> None:
    automaton = compile_spec(load_spec(ROOT / "examples/specs/broken-never-hands-over.yaml"))
    enforcer = Enforcer(automaton)
    enforcer.step("B3", (0.0, 0.9, 0.0), speed=15.0)
    held = [enforcer.step("N", (0.0, 0.0, 0.0), speed=0.0) for _ in range(100)]
    assert not any(d.handover for d in held) and held[-1].state == "L3"
    result = check(automaton).result("safe_disengagement")
    assert not result.holds
    assert [s.target for s in result.trace] == ["L3", "L3"]


# -- the outcome-level check, confirmed on the runtime --------------------------------------

_RISKY_OVERRIDES = (
    {"from": "NOMINAL", "band": "B1", "stopped": True, "fault": False, "to": "MANUAL"},
    {"from": "L2", "band": "N", "fault": True, "to": "MANUAL"},
    {"from": "DISENGAGED", "band": "B3", "human": "reengage", "to": "NOMINAL"},
    {"from": "L3", "band": "N", "stopped": True, "to": "L3"},
    {"from": "L3", "band": "B3", "stopped": False, "to": "DISENGAGED"},
    {"from": "MANUAL", "band": "N", "human": "reengage", "fault": True, "to": "NOMINAL"},
    {"from": "NOMINAL", "band": "B2", "to": "L3"},
)


@st.composite
def risky_specs(draw: st.DrawFn) -> GuardSpec:
    """Well-designed specs with some risky overrides and any fault band."""
    document: dict[str, Any] = copy.deepcopy(draw(spec_documents()))
    document["timing"]["fault_band"] = draw(st.sampled_from(["N", "B1", "B2", "B3", "B3"]))
    picked = draw(st.lists(st.sampled_from(_RISKY_OVERRIDES), max_size=2, unique_by=str))
    document["overrides"] = [dict(o) for o in picked]
    return spec_from_data(document)


steps_without_takeover = st.lists(
    st.tuples(
        st.integers(0, 4),  # zone (clipped to the spec's zones)
        st.booleans(),  # stopped
        st.sampled_from(["none", "none", "reengage"]),
        st.booleans(),  # fault
    ),
    max_size=40,
)


@given(risky_specs(), steps_without_takeover)
def test_a_proved_spec_never_lets_danger_through_on_the_runtime(
    spec: GuardSpec, steps: list
) -> None:
    automaton = compile_spec(spec)
    report = check(automaton)
    floor = spec.actions["emergency_brake"].min_brake
    zones = automaton.signal_zones[0]
    top = len(zones) - 1
    if not report.holds:
        note(f"violated: {report.violated}")
        # every behavioural counterexample is a real run of the runtime enforcer
        for result in report.results:
            if not result.holds and result.trace:
                _replay(automaton, result.trace)
        return
    enforcer = Enforcer(automaton)
    for zone, stopped, human, fault in steps:
        zone = min(zone, top)
        verdict = None if fault else zones[zone]
        speed = 0.0 if stopped else spec.vehicle.stop_speed + 10.0
        held_in_l3 = enforcer.level == 3 and enforcer.mode != "manual"
        decision = enforcer.step(verdict, (0.0, 0.9, 0.0), speed, human)
        if not stopped and (zone == top or fault):
            assert decision.command.throttle == 0.0, decision
            assert decision.command.brake >= floor, decision
        if stopped and held_in_l3 and human == "none":
            assert decision.handover or "safe_disengagement" not in spec.levels[2].actions


# -- warnings: printed, exit 0 ----------------------------------------------------------------


def _paper(**changes: Any) -> dict[str, Any]:
    document = yaml.safe_load((ROOT / "specs" / "deepguard.yaml").read_text())
    for path, value in changes.items():
        section, key = path.split("__")
        document[section][key] = value
    return document


def test_a_handover_while_moving_is_a_warning_with_a_trace() -> None:
    document = _paper()
    document["overrides"] = [{"from": "L3", "band": "B3", "stopped": False, "to": "DISENGAGED"}]
    report = check(compile_spec(spec_from_data(document)))
    assert report.holds
    (warning,) = report.warnings
    assert warning.id == "handover_while_moving"
    assert [s.target for s in warning.trace] == ["L3", "DISENGAGED"]
    assert warning.render().startswith("warning   handover_while_moving")


def test_a_fault_band_below_the_top_trigger_is_a_warning_when_faults_still_brake() -> None:
    braking_l2 = ["self_healing", "lane_departure_warning", "speed_reduction", "emergency_brake"]
    document = _paper(timing__fault_band="B2")
    document["levels"]["L2"]["actions"] = braking_l2
    report = check(compile_spec(spec_from_data(document)))
    # faults still brake; but a v1 L2 that brakes leaves L3 nothing to add (issue 19)
    assert report.violated == ("levels_restrict",)
    assert [w.id for w in report.warnings] == ["fault_band_below_top_trigger"]
    assert report.warnings[0].field == "timing.fault_band"
    # the same fault band without a braking L2 is an error
    report = check(compile_spec(spec_from_data(_paper(timing__fault_band="B2"))))
    assert "fail_safe_fault" in report.violated


def test_an_l3_without_safe_disengagement_is_a_warning() -> None:
    document = _paper()
    document["levels"]["L3"]["actions"].remove("safe_disengagement")
    report = check(compile_spec(spec_from_data(document)))
    assert report.holds
    assert [w.id for w in report.warnings] == ["no_safe_disengagement"]
    certificate = make_certificate(report)
    assert certificate.result == "proved" and len(certificate.warnings) == 1


def test_check_exits_0_on_a_spec_with_warnings(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    document = _paper()
    document["levels"]["L3"]["actions"].remove("safe_disengagement")
    path = tmp_path / "no-handover.json"
    path.write_text(json.dumps(document))
    assert main(["check", str(path)]) == EXIT_OK
    capsys.readouterr()
    assert main(["check", str(path), "--json"]) == EXIT_OK
    (warning,) = json.loads(capsys.readouterr().out)["warnings"]
    assert "no_safe_disengagement" in warning


# -- the catalogue, the checker's API and mutation testing -----------------------------------


def test_every_catalogue_entry_is_documented() -> None:
    docs = (ROOT / "docs" / "properties.md").read_text()
    for prop in CATALOGUE:
        assert f"`{prop.id}`" in docs, prop.id


def test_unknown_property_is_a_proof_error(paper_automaton: Automaton) -> None:
    with pytest.raises(ProofError, match="unknown properties"):
        check(paper_automaton, ["no_such_property"])


@pytest.mark.parametrize("sample", [0, -5, True, 2.5])
def test_an_empty_or_negative_mutant_sample_is_refused(
    paper_automaton: Automaton, sample: object
) -> None:
    with pytest.raises(ProofError) as info:
        run_mutation_campaign(paper_automaton, sample=sample)  # type: ignore[arg-type]
    assert isinstance(info.value, DeepGuardError) and "positive integer" in str(info.value)


def test_mutation_runs_without_tqdm(
    paper_automaton: Automaton, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    monkeypatch.setitem(sys.modules, "tqdm", None)  # import tqdm now raises ImportError
    report = run_mutation_campaign(paper_automaton, sample=30, progress=True)
    assert report.mutants == 30 and report.score == 1.0


@pytest.mark.parametrize(
    ("sample", "new_kills"),
    [(300, 20), pytest.param(1500, 100, marks=pytest.mark.slow)],
)
def test_new_properties_kill_mutants_the_old_catalogue_missed(
    paper_automaton: Automaton, sample: int, new_kills: int
) -> None:
    report = run_mutation_campaign(paper_automaton, sample=sample, seed=0)
    assert report.score == 1.0 and report.false_alarms == 0
    new = {p.id for p in CATALOGUE} - OLD_CATALOGUE
    assert sum(report.kills_by_property[p] for p in new) > new_kills, report.kills_by_property


# -- the largest timings the schema allows ---------------------------------------------------


@pytest.mark.slow
def test_the_largest_timings_compile_and_prove(paper_document: dict) -> None:
    from deepguard.specs.v1 import MAX_RECOVER_AFTER, MAX_WARNING_AFTER

    paper_document["timing"].update(
        warning_after=MAX_WARNING_AFTER, recover_after=MAX_RECOVER_AFTER
    )
    automaton = compile_spec(spec_from_data(paper_document))
    assert len(automaton.states) == 1 + MAX_WARNING_AFTER + 2 * MAX_RECOVER_AFTER + 3
    assert check(automaton).holds


def test_timings_above_the_bounds_are_refused(paper_document: dict) -> None:
    from deepguard.specs.v1 import MAX_RECOVER_AFTER

    paper_document["timing"]["recover_after"] = MAX_RECOVER_AFTER + 1
    with pytest.raises(Exception) as info:
        spec_from_data(paper_document)
    assert "recover_after" in str(info.value)
    with pytest.raises(SpecError, match="less than or equal to"):
        load_spec(json.dumps(paper_document))
