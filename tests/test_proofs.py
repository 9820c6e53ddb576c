"""The prover: the catalogue holds on every well-designed spec, every broken spec is rejected
with the right property and a shortest trace, and mutation testing scores the checker."""

from __future__ import annotations

import json
from typing import Any

import networkx as nx
import pytest
from hypothesis import given

from deepguard.enforcer import IDENTITY, Automaton, Edit, compile_spec
from deepguard.proofs import (
    PROPERTY_IDS,
    Certificate,
    CertificateError,
    check,
    make_certificate,
    run_mutation_campaign,
    verify_certificate,
    violations,
)
from deepguard.proofs.strategies import any_spec_documents, guard_specs
from deepguard.specs import GuardSpec, SpecError, spec_from_data


def test_paper_spec_proves_every_property(paper_automaton: Automaton) -> None:
    report = check(paper_automaton)
    assert report.violated == ()
    assert [r.id for r in report.results] == list(PROPERTY_IDS)
    assert report.reachable == report.states == len(paper_automaton.states)
    # the resume properties hold vacuously: the paper spec has no resume rule
    assert all(r.cases > 0 for r in report.results if not r.id.startswith("resume_"))


@given(guard_specs())
def test_every_well_designed_spec_compiles_to_a_machine_with_every_property(
    spec: GuardSpec,
) -> None:
    automaton = compile_spec(spec)
    report = check(automaton)
    assert report.holds, [r.render() for r in report.results if not r.holds]
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    assert violations(automaton, table.next_state, edits) == set()


def _broken(document: dict[str, Any], defect: str) -> dict[str, Any]:
    levels, actions, timing = document["levels"], document["actions"], document["timing"]
    if defect == "l2_missing_l1_action":
        levels["L2"]["actions"].remove("lane_departure_warning")
    elif defect == "deescalates_under_anomaly":
        document["overrides"] = [{"from": "L2", "band": "B1", "to": "L1"}]
    elif defect == "b3_keeps_throttle":
        actions["emergency_brake"]["max_throttle"] = 0.3
        actions["speed_reduction"]["max_throttle"] = 0.5
    elif defect == "l3_without_brake":
        levels["L3"]["actions"].remove("emergency_brake")
    elif defect == "latched_l1":
        levels["L1"]["actions"].remove("self_healing")
        levels["L2"]["actions"].remove("self_healing")
        levels["L3"]["actions"].remove("self_healing")
    elif defect == "swapped_triggers":
        levels["L2"]["trigger"], levels["L3"]["trigger"] = "B3", "B2"
    elif defect == "unreachable_l2":
        levels["L2"]["trigger"] = "B3"
    elif defect == "nominal_override":
        document["overrides"] = [{"from": "NOMINAL", "band": "N", "to": "L1"}]
    elif defect == "auto_reengage":
        document["overrides"] = [{"from": "DISENGAGED", "band": "N", "to": "NOMINAL"}]
    elif defect == "manual_forever":
        document["overrides"] = [
            {"from": "MANUAL", "band": "N", "human": "reengage", "to": "MANUAL"}
        ]
    elif defect == "l2_weaker_than_l1":
        levels["L2"]["actions"] = ["self_healing", "speed_reduction"]
        levels["L1"]["actions"] = ["self_healing", "lane_departure_warning"]
        levels["L3"]["actions"] = [
            "self_healing",
            "lane_departure_warning",
            "speed_reduction",
            "emergency_brake",
            "safe_disengagement",
        ]
    elif defect == "slow_recovery_override":
        last = timing["recover_after"] - 1
        document["overrides"] = [{"from": f"L1.r{last}", "band": "N", "to": "L1.r0"}]
    elif defect == "manual_without_takeover":
        document["overrides"] = [
            {"from": "L1", "band": "B1", "stopped": True, "fault": False, "to": "MANUAL"}
        ]
    elif defect == "fault_as_nominal":
        timing["fault_band"] = "N"
    elif defect == "fault_as_b1":
        timing["fault_band"] = "B1"
    elif defect == "never_hands_over":
        document["overrides"] = [
            {"from": "L3", "band": band, "stopped": True, "to": "L3"}
            for band in ("N", "B1", "B1+", "B2", "B3")
        ]
    elif defect == "reengage_while_faulted":
        document["overrides"] = [
            {"from": "MANUAL", "band": "N", "human": "reengage", "fault": True, "to": "NOMINAL"}
        ]
    elif defect == "b2_stays_in_l1":
        document["overrides"] = [{"from": "L1", "band": "B2", "fault": False, "to": "L1"}]
    elif defect == "ignores_takeover":
        document["overrides"] = [{"from": "L2", "band": "B1", "human": "takeover", "to": "L2"}]
    elif defect == "early_recovery":
        document["overrides"] = [{"from": "L1.r0", "band": "N", "fault": False, "to": "NOMINAL"}]
    elif defect == "warned_transient_heals":
        document["overrides"] = [{"from": "L1.r3", "band": "B1", "to": "L1.heal1"}]
    elif defect == "heals_forever":
        last = timing["warning_after"]
        document["overrides"] = [{"from": f"L1.heal{last}", "band": "B1", "to": "L1.heal1"}]
    elif defect == "heals_in_warn_zone":
        document["overrides"] = [{"from": "NOMINAL", "band": "B1+", "to": "L1.heal1"}]
    else:  # pragma: no cover
        raise AssertionError(defect)
    return document


@pytest.mark.parametrize(
    ("defect", "expected"),
    [
        ("l2_missing_l1_action", "nested_actions"),
        ("deescalates_under_anomaly", "no_deescalation_under_anomaly"),
        ("b3_keeps_throttle", "same_step_reaction"),
        ("l3_without_brake", "same_step_reaction"),
        ("swapped_triggers", "escalation_order"),
        ("unreachable_l2", "reachability"),
        ("nominal_override", "transparency"),
        ("auto_reengage", "handover_exit"),
        ("manual_forever", "no_deadlock"),
        ("l2_weaker_than_l1", "restrictiveness"),
        ("slow_recovery_override", "bounded_recovery"),
        ("manual_without_takeover", "manual_only_by_takeover"),
        ("manual_without_takeover", "outcome_safety"),
        ("fault_as_nominal", "fail_safe_fault"),
        ("fault_as_b1", "fail_safe_fault"),
        ("never_hands_over", "safe_disengagement"),
        ("reengage_while_faulted", "fail_safe_fault"),
        ("b2_stays_in_l1", "level_response"),
        ("ignores_takeover", "takeover_honoured"),
        ("early_recovery", "recovery_dwell"),
        ("warned_transient_heals", "bounded_healing"),
        ("heals_forever", "bounded_healing"),
        ("heals_in_warn_zone", "bounded_healing"),
    ],
)
def test_broken_spec_is_rejected_with_the_right_property_and_a_trace(
    paper_document: dict, defect: str, expected: str
) -> None:
    spec = spec_from_data(_broken(paper_document, defect))
    automaton = compile_spec(spec)
    report = check(automaton)
    assert expected in report.violated, report.violated
    result = report.result(expected)
    if expected not in ("nested_actions", "reachability"):
        assert result.trace, "a behavioural violation comes with a counterexample"
        assert result.trace[0].source == "NOMINAL"
        # the trace is executable: each step's source is the previous step's target
        for a, b in zip(result.trace, result.trace[1:]):
            assert a.target == b.source
    # the independent oracle agrees on what is broken
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    assert violations(automaton, table.next_state, edits) == set(report.violated)


def test_counterexamples_are_shortest(paper_document: dict) -> None:
    # B3 reaction broken only in L2: the shortest way there is one B2 step
    spec = spec_from_data(paper_document)
    automaton = compile_spec(spec)
    edges = tuple(
        (src, sym, dst, Edit(max_throttle=0.5) if src == "L2.r3" and dst == "L3" else edit, why)
        for src, sym, dst, edit, why in automaton.edges
    )
    result = check(automaton.replace_edges(edges)).result("same_step_reaction")
    assert not result.holds
    # NOMINAL -B2-> L2.r0 -N-> L2.r1 -N-> L2.r2 -N-> L2.r3 -B3-> L3
    assert len(result.trace) == 5
    assert [s.target for s in result.trace] == ["L2.r0", "L2.r1", "L2.r2", "L2.r3", "L3"]


def test_a_level_whose_actions_are_not_applied_is_caught(paper_automaton: Automaton) -> None:
    # a machine (no spec can compile to it) entering L2 with only L1's warning
    warning_only = Edit(warning=True)
    edges = tuple(
        (src, sym, dst, warning_only if (src, dst) == ("NOMINAL", "L2.r0") else edit, why)
        for src, sym, dst, edit, why in paper_automaton.edges
    )
    broken = paper_automaton.replace_edges(edges)
    report = check(broken)
    assert report.violated == ("actions_applied",)
    assert [s.target for s in report.result("actions_applied").trace] == ["L2.r0"]
    table = broken.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    assert violations(broken, table.next_state, edits) == {"actions_applied"}


def test_missing_and_duplicate_transitions_break_determinism(paper_automaton: Automaton) -> None:
    graph: nx.MultiDiGraph = paper_automaton.graph.copy()
    b3_moving = paper_automaton.alphabet.index(((4,), (False,), 1, "none"))
    graph.remove_edge("L2.r0", "L3", key=b3_moving)
    report = check(paper_automaton, graph=graph)
    assert "determinism_totality" in report.violated
    assert "no transition" in report.result("determinism_totality").message
    graph = paper_automaton.graph.copy()
    graph.add_edge("NOMINAL", "L3", key=0, edit=IDENTITY)
    report = check(paper_automaton, graph=graph)
    assert "2 transitions" in report.result("determinism_totality").message


def test_certificate_round_trip_and_tamper_detection(paper_spec: GuardSpec, tmp_path) -> None:
    automaton = compile_spec(paper_spec)
    cert = make_certificate(check(automaton))
    path = tmp_path / "cert.json"
    cert.write(path)
    loaded = Certificate.read(path)
    assert loaded == cert and loaded.result == "proved"
    assert {p.id for p in loaded.properties} == set(PROPERTY_IDS)
    assert json.loads(path.read_text())["spec_sha256"] == paper_spec.sha256()
    assert verify_certificate(loaded, automaton)
    other = compile_spec(paper_spec.model_copy(update={"name": "renamed"}))
    with pytest.raises(CertificateError):
        verify_certificate(loaded, other)


def test_mutation_sample_of_the_paper_spec_is_fully_caught(paper_automaton: Automaton) -> None:
    report = run_mutation_campaign(paper_automaton, sample=400, seed=7)
    assert report.mutants == 400
    assert report.breaking > 100  # the sample is not made of harmless mutants
    assert report.missed == [] and report.score == 1.0
    assert report.false_alarms == 0


@pytest.mark.slow
def test_full_mutation_campaign_of_a_small_paper_variant(paper_document: dict) -> None:
    paper_document["timing"].update(warning_after=2, recover_after=3)
    automaton = compile_spec(spec_from_data(paper_document))
    report = run_mutation_campaign(automaton)
    assert report.score == 1.0 and report.false_alarms == 0


@given(any_spec_documents())
def test_checker_and_independent_oracle_agree_on_arbitrary_specs(document: dict) -> None:
    spec = spec_from_data(document)
    try:
        automaton = compile_spec(spec)
    except SpecError as err:  # an override naming a state this timing does not create
        assert err.loc[0] == "overrides"
        return
    report = check(automaton)
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    assert set(report.violated) == violations(automaton, table.next_state, edits)
