"""Resuming the ADS (issue 22, item 3), the proofs: the three properties of a ``resume:`` rule
proved on the example by checker and oracle, each shown to catch a broken automaton (checker,
oracle and, under ``-m slow``, SPIN), checker and oracle (and SPIN, slow) agreeing on drawn
rules, the C backend deciding drawn rules as Python does, and mutation testing (slow)."""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from deepguard.enforcer import Automaton, Enforcer, compile_spec, native
from deepguard.enforcer.compiler import level_edit
from deepguard.proofs import check
from deepguard.proofs.checker import render_result
from deepguard.proofs.oracle import violations
from deepguard.specs import load_spec

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "specs" / "v2-resume.yaml"
TEXT = EXAMPLE.read_text()
RESUME_PROPERTIES = ("resume_evidence", "resume_capped", "resume_restops")
CMD = (0.1, 0.8, 0.0)


@pytest.fixture(scope="module")
def automaton() -> Automaton:
    return compile_spec(load_spec(EXAMPLE))


def _tables(a: Automaton) -> tuple[Any, Any]:
    t = a.table
    return t.next_state, [[t.edits[o] for o in row] for row in t.output]


def _mutant(a: Automaton, src: str, pick: Any, dst: str, edit: Any = None) -> Automaton:
    """``a`` with the transitions of ``src`` on the symbols ``pick`` accepts sent to ``dst``
    (output: ``edit``, default the edit the original edges into ``dst`` carry)."""
    into = {a.alphabet[sym].speed: e for _, sym, d, e, _ in a.edges if d == dst}
    edges = []
    for s, sym, d, e, why in a.edges:
        if s == src and pick(a, sym):
            d, e = dst, edit if edit is not None else into[a.alphabet[sym].speed]
        edges.append((s, sym, d, e, why))
    return a.replace_edges(tuple(edges))


def _is(a: Automaton, sym: int, text: str) -> bool:
    return a.describe_symbol(sym) == text


# -- the properties -----------------------------------------------------------------------------
def test_the_example_proves_every_property_with_both_engines(automaton: Automaton) -> None:
    report = check(automaton)
    assert report.holds, report.violated
    assert all(report.result(p).cases > 0 for p in RESUME_PROPERTIES)
    assert violations(automaton, *_tables(automaton)) == set()
    words = [render_result(report.result(p), automaton.spec) for p in RESUME_PROPERTIES]
    assert "after 50 consecutive steps" in words[0] and "above 10 m/s" in words[1]
    assert "cte at B3" in words[2] and "protects every requirement" in words[2]


def _mutants(a: Automaton) -> dict[str, Automaton]:
    slow = level_edit(a.spec, 3, 2)  # slow's own edit at 10..12 m/s: no cap
    return {
        # a resume after 11 steps of evidence instead of 50
        "resume_evidence": _mutant(
            a,
            "MANUAL.c10",
            lambda a, s: _is(a, s, "novelty=B2 cte=N speed=0.5..10 reengage"),
            "slow.resumed.r0",
        ),
        # the resume step drives without the cap (slow's own hold throttle 0.4 at 10..12 m/s)
        "resume_capped": _mutant(
            a,
            "MANUAL.c49",
            lambda a, s: _is(a, s, "novelty=B1 cte=N speed=10..12 reengage"),
            "slow.resumed.r0",
            slow,
        ),
        # a drift at its top band while resumed, under novelty B1, keeps driving resumed
        "resume_restops": _mutant(
            a,
            "slow.resumed.r3",
            lambda a, s: _is(a, s, "novelty=B1 cte=B3 speed=10..12"),
            "slow.resumed.r0",
        ),
    }


@pytest.mark.parametrize("prop", RESUME_PROPERTIES)
def test_each_property_catches_its_broken_automaton(automaton: Automaton, prop: str) -> None:
    mutant = _mutants(automaton)[prop]
    result = check(mutant, [prop]).results[0]
    assert not result.holds and result.trace, prop
    assert result.trace[-1].source in {s.name for s in mutant.states}
    assert prop in violations(mutant, *_tables(mutant))
    assert check(automaton, [prop]).results[0].holds  # the mutation is what breaks it


def test_a_short_or_blind_rule_is_rejected_with_a_trace() -> None:
    short = check(compile_spec(load_spec(TEXT.replace("after: 50 ", "after: 10 "))))
    assert short.violated == ("resume_evidence",)
    assert "less than the 0.5 s" in short.result("resume_evidence").message
    blind = compile_spec(load_spec(TEXT.replace("calm: [cte]", "calm: [novelty]")))
    result = check(blind, ["resume_evidence"]).results[0]
    assert not result.holds and result.trace[-1].target == "slow.resumed.r0"
    assert "cte=B1" in result.render()  # steps the prover does not count as evidence
    assert "resume_evidence" in violations(blind, *_tables(blind))


@pytest.mark.slow
@pytest.mark.skipif(__import__("shutil").which("spin") is None, reason="SPIN is not installed")
def test_spin_catches_the_broken_automata_too(automaton: Automaton) -> None:
    from deepguard.proofs.spin import check_with_spin

    for prop, mutant in _mutants(automaton).items():
        spin, own = check_with_spin(mutant, [prop]).results[0], check(mutant, [prop]).results[0]
        assert not spin.holds and len(spin.trace) == len(own.trace) > 0, prop  # shortest both


SMALL = """
spec_version: 2
name: small-resume
requirements: {SR1: {kind: lane_keeping, max_cross_track_error: 3.0}}
signals:
  x: {cuts: {B1: 1.0, B2: 2.0}}
  y: {cuts: {B1: 0.5}, role: advisory}
vehicle: {speed_cuts: [CUT]}
levels:
  - {name: warn, trigger: {any: ["x >= B1", "y >= B1"]}, protects: [SR1],
     actions: [lane_departure_warning], recover_after: 10}
  - {name: slow, trigger: {all: ["x >= B1", "y >= B1"]}, protects: [SR1],
     actions: [lane_departure_warning, speed_reduction], recover_after: 10, latched: LATCHED}
  - {name: stop, trigger: "x >= B2", protects: [SR1],
     actions: [lane_departure_warning, speed_reduction, emergency_brake, safe_disengagement]}
timing: {fps: 20.0}
"""


def _small(
    after: int, calm: Any, target: float, brake: float, hold: float, cut: float, latched: bool
) -> str:
    """The small spec with a resume rule of these parameters."""
    rule: dict[str, Any] = {
        "after": after,
        "speed_cap": {"target": target, "brake": brake, "hold_throttle": hold},
    }
    if calm is not None:
        rule["calm"] = calm
    body = SMALL.replace("CUT", str(cut)).replace("LATCHED", str(latched).lower())
    return body + f"resume: {json.dumps(rule)}\n"


RULES = {
    "after": st.integers(1, 14),
    "calm": st.sampled_from([None, ["x"], ["y"], ["x", "y"]]),
    "target": st.sampled_from([0.5, 3.0, 8.0, 20.0]),
    "brake": st.sampled_from([0.1, 0.8, 1.0]),
    "hold": st.sampled_from([0.0, 0.3, 1.0]),
    "cut": st.sampled_from([5.0, 8.0]),
    "latched": st.booleans(),
}


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**RULES)
def test_checker_and_oracle_agree_on_drawn_rules(
    after: int, calm: Any, target: float, brake: float, hold: float, cut: float, latched: bool
) -> None:
    text = _small(after, calm, target, brake, hold, cut, latched)
    a = compile_spec(load_spec(text))
    report = check(a)
    assert set(report.violated) == violations(a, *_tables(a)), text
    if calm == ["y"]:  # the decisive x left out: a resume on x=B1 is no evidence
        assert "resume_evidence" in report.violated
    if after >= 10 and calm != ["y"] and brake <= 0.8:
        assert report.holds, (text, report.violated)


@pytest.mark.skipif(native.native_available() is not None, reason="no C compiler")
@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**RULES)
def test_the_c_backend_resumes_as_python_on_drawn_rules(**rule: Any) -> None:
    a = compile_spec(load_spec(_small(**rule)))
    python, c = Enforcer(a), Enforcer(a, backend="c")
    rng = random.Random(rule["after"])
    for _ in range(3_000):
        calm = rng.random() < 0.95
        verdicts = {"x": "N" if calm else rng.choice(("B1", "B2", None)), "y": rng.choice("NB")}
        verdicts["y"] = "N" if verdicts["y"] == "N" else "B1"
        human = rng.choices(("none", "takeover", "reengage"), (70, 2, 28))[0]
        args = (verdicts, CMD, rng.choice((0.0, 2.0, 4.0, 6.0, 9.0, 25.0)), human)
        assert c.step(*args) == python.step(*args), args


@pytest.mark.slow
def test_mutation_testing_of_the_example_has_score_one_and_no_false_alarm(
    automaton: Automaton,
) -> None:
    from deepguard.proofs.mutation import run_mutation_campaign

    report = run_mutation_campaign(automaton, sample=300, seed=3)
    assert (report.score, report.false_alarms) == (1.0, 0)
    assert report.kills_by_property["resume_evidence"] > 0


@pytest.mark.slow
@pytest.mark.skipif(__import__("shutil").which("spin") is None, reason="SPIN is not installed")
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(**RULES)
def test_spin_agrees_with_the_checker_on_drawn_rules(**rule: Any) -> None:
    from deepguard.proofs.spin import check_with_spin

    a = compile_spec(load_spec(_small(**rule)))
    assert set(check_with_spin(a).violated) == set(check(a).violated)
