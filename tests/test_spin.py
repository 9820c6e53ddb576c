"""SPIN agrees with the built-in checker (issue 14).

On the shipped spec, every hand-broken spec (v1 and v2), the v2 examples, hypothesis-generated
v1 and v2 specs and single-point mutants of a v1 and a v2 automaton,
:func:`~deepguard.proofs.spin.check_with_spin` and :func:`~deepguard.proofs.checker.check` must
give the same verdict for every property; a disagreement fails with both traces. The long
version (a few hundred automata) is ``slow``.
"""

from __future__ import annotations

import random
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from deepguard.enforcer import Automaton, compile_spec
from deepguard.proofs.checker import check
from deepguard.proofs.machine import render_trace
from deepguard.proofs.mutation import enumerate_mutants
from deepguard.proofs.spin import check_with_spin, spin_available
from deepguard.proofs.strategies import any_spec_documents, guard_specs, v2_spec_documents
from deepguard.specs import (
    DeepGuardError,
    GuardSpec,
    SpecV2,
    load_spec,
    shipped_spec_path,
    spec_from_data,
)

pytestmark = pytest.mark.skipif(not spin_available(), reason="SPIN (Debian: spin) not installed")

EXAMPLES = Path(__file__).resolve().parents[1] / "examples" / "specs"
BROKEN = sorted(EXAMPLES.glob("broken-*.yaml"))
V2_EXAMPLES = [
    # the largest example (~18 s of SPIN) runs under -m slow; the checker proves it by default
    pytest.param(p, marks=pytest.mark.slow) if p.stem == "v2-three-signals" else p
    for p in sorted(EXAMPLES.glob("v2-*.yaml"))
]
OTHER_SHIPPED = [
    # deepguard-resume (~30 s of SPIN) runs under -m slow: by default SPIN checks the resume
    # rule on examples/specs/v2-resume.yaml, and the checker proves deepguard-resume
    pytest.param(p, marks=pytest.mark.slow) if p.stem == "deepguard-resume" else p
    for p in sorted(shipped_spec_path().parent.glob("*.yaml"))
    if p != shipped_spec_path()
]
#: violated without a trace: decided on the spec (issue 19's spec-level properties, the nesting
#: of the actions) or from the reachability walks
TRACELESS = frozenset(
    {
        "reachability",
        "nested_actions",
        "levels_restrict",
        "absolute_floors",
        "dwell_floor",
        "measured_cuts",
    }
)


def assert_agree(automaton: Automaton) -> None:
    """Same verdict for every property, or fail with both traces."""
    ours, spins = check(automaton), check_with_spin(automaton)
    lines = []
    for mine, theirs in zip(ours.results, spins.results):
        assert mine.id == theirs.id
        if mine.holds != theirs.holds:
            lines.append(
                f"{mine.id}: built-in {'proved' if mine.holds else 'VIOLATED'} "
                f"[{render_trace(mine.trace)}] / SPIN {'proved' if theirs.holds else 'VIOLATED'}"
                f" [{render_trace(theirs.trace)}]"
            )
    assert not lines, "\n".join(lines)


def mutants(automaton: Automaton, count: int, seed: int) -> list[Automaton]:
    """``count`` single-point mutants (one transition's target or edit changed)."""
    chosen = random.Random(seed).sample(list(enumerate_mutants(automaton)), count)
    out = []
    for m in chosen:
        edges = tuple(
            (src, sym, m.target, m.edit, why) if (src, sym) == (m.state, m.symbol) else edge
            for edge in automaton.edges
            for src, sym, _, _, why in [edge]
        )
        out.append(automaton.replace_edges(edges))
    return out


def test_spin_proves_the_shipped_spec() -> None:
    report = check_with_spin(compile_spec(load_spec(shipped_spec_path())))
    assert report.holds and len(report.results) == 30


@pytest.mark.parametrize("path", OTHER_SHIPPED, ids=lambda p: p.stem)
def test_spin_and_the_checker_prove_the_other_shipped_specs(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    report = check_with_spin(automaton)
    assert report.holds and len(report.results) == 30, report.violated
    assert check(automaton).holds


@pytest.mark.parametrize("path", BROKEN, ids=lambda p: p.stem)
def test_spin_refutes_every_broken_spec_with_a_trace(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    report, ours = check_with_spin(automaton), check(automaton)
    assert not report.holds
    assert report.violated == ours.violated
    assert all(report.result(p).trace for p in report.violated if p not in TRACELESS)
    # pan -i on the -DREACH verifier: as short as the built-in checker's shortest traces
    assert [len(report.result(p).trace) for p in report.violated] == [
        len(ours.result(p).trace) for p in ours.violated
    ]


@pytest.mark.parametrize("path", V2_EXAMPLES, ids=lambda p: getattr(p, "stem", None))
def test_spin_and_the_checker_prove_every_v2_example(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    report = check_with_spin(automaton)
    assert report.holds and len(report.results) == 30, report.violated
    assert check(automaton).holds


def test_spin_trace_of_a_v2_violation_is_a_real_run() -> None:
    automaton = compile_spec(load_spec(EXAMPLES / "broken-v2-speed-alone.yaml"))
    trace = check_with_spin(automaton, ["transparency"]).result("transparency").trace
    assert trace[0].source == automaton.initial and trace[-1].target == "limit.r0"
    assert "novelty=N speed>15" in trace[-1].symbol
    assert all(a.target == b.source for a, b in zip(trace, trace[1:]))


def test_spin_trace_is_a_real_run_of_the_machine() -> None:
    automaton = compile_spec(load_spec(EXAMPLES / "broken-keeps-throttle.yaml"))
    trace = check_with_spin(automaton).result("same_step_reaction").trace
    assert trace[0].source == automaton.initial
    assert all(a.target == b.source for a, b in zip(trace, trace[1:]))


def test_spin_agrees_on_mutants_of_the_shipped_automaton() -> None:
    for automaton in mutants(compile_spec(load_spec(shipped_spec_path())), 2, seed=14):
        assert_agree(automaton)


@pytest.mark.slow  # ~20-40 s; the shipped automaton's mutants are checked by default
def test_spin_agrees_on_mutants_of_a_v2_automaton() -> None:
    for automaton in mutants(compile_spec(load_spec(EXAMPLES / "v2-speed-dependent.yaml")), 3, 2):
        assert_agree(automaton)


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(v2_spec_documents())
def test_spin_agrees_on_generated_v2_specs(document: dict) -> None:
    assert_agree(compile_spec(SpecV2.model_validate(document)))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(guard_specs())
def test_spin_agrees_on_generated_specs(spec: GuardSpec) -> None:
    assert_agree(compile_spec(spec))


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_spec_documents())
def test_spin_agrees_on_arbitrary_specs(document: dict) -> None:
    try:
        automaton = compile_spec(spec_from_data(document))
    except DeepGuardError:
        return
    assert_agree(automaton)


@pytest.mark.slow
def test_spin_agrees_on_a_few_hundred_automata() -> None:
    shipped = compile_spec(load_spec(shipped_spec_path()))
    for automaton in mutants(shipped, 200, seed=1):
        assert_agree(automaton)

    @settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck))
    @given(any_spec_documents())
    def arbitrary(document: dict) -> None:
        try:
            automaton = compile_spec(spec_from_data(document))
        except DeepGuardError:
            return
        assert_agree(automaton)

    arbitrary()
    for automaton in mutants(compile_spec(load_spec(V2_EXAMPLES[0])), 30, seed=3):
        assert_agree(automaton)

    @settings(max_examples=40, deadline=None, suppress_health_check=list(HealthCheck))
    @given(v2_spec_documents())
    def drawn_v2(document: dict) -> None:
        assert_agree(compile_spec(SpecV2.model_validate(document)))

    drawn_v2()
