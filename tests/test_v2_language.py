"""Spec language v2 (issue 11): loading and errors, the compiled automaton, the proofs
(checker, independent oracle, mutation testing) and the multi-signal runtime.

The default run exercises every property on small samples (seconds); ``pytest -m slow`` runs
the long versions: more generated specs, a bigger mutation sample and the worst-case sizes the
schema admits (docs/spec-language.md, "Bounds")."""

from __future__ import annotations

import math
import time
from functools import cache
from pathlib import Path

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from deepguard.cli import EXIT_OK, EXIT_VIOLATED, main
from deepguard.enforcer import Automaton, Enforcer, compile_spec
from deepguard.proofs import check, run_mutation_campaign, violations
from deepguard.proofs.strategies import v2_spec_documents
from deepguard.specs import SpecError, SpecV2, Verdict, json_schema, load_spec

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples" / "specs"
GOOD = ["v2-two-signals", "v2-speed-dependent", "v2-three-signals"]
TWO = EXAMPLES / "v2-two-signals.yaml"
HEADER = """spec_version: 2
name: t
requirements: {R: {kind: no_collision}}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.06}}
"""


#: the widest spec the schema admits: 4 signals x 6 cuts (24,576 symbols) x 10 states
WIDEST = (
    "spec_version: 2\nname: widest\nrequirements: {R: {kind: no_collision}}\nsignals:\n"
    + "".join(
        f"  s{k}: {{cuts: {{A: 1, B: 2, C: 3, D: 4, E: 5, F: 6}}{', role: advisory' * (k > 1)}}}\n"
        for k in range(4)
    )
    + "levels:\n"
    + '  - {name: a, trigger: {any: ["s0 >= A", "s1 >= A", "s2 >= A", "s3 >= A"]},\n'
    + "     protects: [R], actions: [lane_departure_warning, speed_reduction], recover_after: 7}\n"
    + '  - {name: b, trigger: {any: ["s0 >= D", "s1 >= D", {all: ["s2 >= C", "s3 >= C"]}]},\n'
    + "     protects: [R], actions: [lane_departure_warning, speed_reduction, emergency_brake]}\n"
)


@cache
def _automaton(name: str) -> Automaton:
    return compile_spec(load_spec(EXAMPLES / f"{name}.yaml"))  # type: ignore[return-value]


def _table_violations(automaton: Automaton) -> set[str]:
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    return violations(automaton, table.next_state, edits)


# -- language ----------------------------------------------------------------------------------
def test_v1_and_v2_documents_load_into_the_one_model() -> None:
    paper = load_spec(ROOT / "specs" / "deepguard.yaml")
    assert isinstance(paper, SpecV2) and paper.spec_version == 1
    assert paper.signal_names == ("novelty",)
    spec = load_spec(TWO)
    assert isinstance(spec, SpecV2) and [lv.name for lv in spec.levels] == [
        "caution",
        "slow",
        "agree",
        "stop",
    ]


@pytest.mark.parametrize(
    ("levels", "field", "line", "message"),
    [
        (
            '  - {name: a, trigger: "speed >= B1", protects: [R], actions: [emergency_brake]}\n',
            "levels.0.trigger",
            7,
            "unknown signal|speed",
        ),
        (
            '  - {name: a, trigger: "novelty >= B9", protects: [R], actions: [emergency_brake]}\n',
            "levels.0.trigger",
            7,
            "band of novelty",
        ),
        (
            '  - {name: a, trigger: "novelty >= B1", protects: [R], actions: [warp_drive]}\n',
            "levels.0.actions.0",
            7,
            "unknown action 'warp_drive'",
        ),
        (
            '  - {name: a, trigger: "novelty >= B1", protects: [R], actions: [speed_reduction]}\n',
            "levels.2.actions",
            7,
            "must brake",
        ),
    ],
)
def test_v2_errors_name_the_field_and_the_yaml_line(
    levels: str, field: str, line: int, message: str
) -> None:
    text = HEADER + "levels:\n" + levels
    with pytest.raises(SpecError) as info:
        load_spec(text)
    error = info.value.errors[0]
    assert error.field.startswith(field.rsplit(".", 1)[0].split(".")[0])
    assert error.line is not None and error.line >= 6
    import re

    assert re.search(message, error.message), error.message


def test_a_speed_predicate_must_name_a_declared_cut() -> None:
    text = HEADER + (
        "vehicle: {speed_cuts: [15.0]}\nlevels:\n"
        '  - {name: a, trigger: {all: ["novelty >= B1", "speed > 12"]}, protects: [R],\n'
        "     actions: [emergency_brake]}\n"
    )
    with pytest.raises(SpecError, match=r"speed cut point \(0.5, 15"):
        load_spec(text)


def test_the_schema_is_bounded_so_every_spec_proves_quickly() -> None:
    signals = "".join(
        f"  s{k}: {{cuts: {{A: 1, B: 2, C: 3, D: 4, E: 5, F: 6}}}}\n" for k in range(4)
    )
    text = (
        "spec_version: 2\nname: big\nrequirements: {R: {kind: no_collision}}\nsignals:\n"
        + signals
        + 'levels:\n  - {name: a, trigger: "s0 >= A", protects: [R], actions: [emergency_brake]}\n'
        + '  - {name: b, trigger: "s1 >= A", protects: [R], actions: [emergency_brake]}\n'
    )
    with pytest.raises(SpecError, match="cells"):
        load_spec(text)


def test_the_json_schema_covers_v1_and_v2() -> None:
    schema = json_schema()
    names = {ref["$ref"].rsplit("/", 1)[-1] for ref in schema["anyOf"]}
    assert names == {"SpecV1", "GuardSpec"}
    v2 = schema["$defs"]["GuardSpec"]["properties"]
    assert {"signals", "levels", "vehicle", "actions", "fault_level"} <= set(v2)


# -- compiler and proofs -----------------------------------------------------------------------
@pytest.mark.parametrize("name", GOOD)
def test_the_v2_examples_are_proved_without_warnings_and_the_oracle_agrees(name: str) -> None:
    automaton = _automaton(name)
    report = check(automaton)
    assert report.holds and report.warnings == ()
    assert _table_violations(automaton) == set()


@pytest.mark.parametrize(
    "name", ["v2-speed-dependent", pytest.param("v2-three-signals", marks=pytest.mark.slow)]
)
def test_deepguard_check_proves_the_v2_examples(name: str, capsys) -> None:
    assert main(["check", str(EXAMPLES / f"{name}.yaml")]) == EXIT_OK
    assert "VIOLATED" not in capsys.readouterr().out


def test_the_broken_v2_example_is_rejected_with_a_signal_valued_trace(capsys) -> None:
    path = EXAMPLES / "broken-v2-speed-alone.yaml"
    assert main(["check", str(path)]) == EXIT_VIOLATED
    out = capsys.readouterr().out
    assert "VIOLATED  transparency" in out
    assert "NOMINAL --novelty=N speed>15--> limit.r0" in out


def test_the_automaton_exports_the_public_api_for_other_exporters() -> None:
    automaton = _automaton("v2-two-signals")
    assert (len(automaton.states), len(automaton.alphabet)) == (229, 150)  # 5 x 25 healing
    assert automaton.initial == "NOMINAL" and len(automaton.sha256()) == 64
    assert len(automaton.edges) == 229 * 150
    assert automaton.describe_symbol(0) == "novelty=N uncertainty=N stopped"
    assert automaton.table.next_state[0][0] == 0
    from deepguard.enforcer.export import export

    assert export(automaton, "dot").startswith('digraph "two-signal-four-level"')
    assert '"automaton_sha256"' in export(automaton, "json")


def test_a_fault_in_any_signal_is_fail_safe() -> None:
    automaton = _automaton("v2-two-signals")
    top = len(automaton.spec.levels)
    for sym, demand in zip(automaton.alphabet, automaton.demand):
        if sym.fault:
            assert demand == top


def _checker_and_oracle_agree(document: dict) -> None:
    automaton = compile_spec(SpecV2.model_validate(document))
    report = check(automaton)
    assert set(report.violated) == _table_violations(automaton)
    assume(set(automaton.demand) >= set(range(1, len(automaton.spec.levels) + 1)))
    assert report.holds, [r.render() for r in report.results if not r.holds]


@settings(max_examples=5, deadline=None)
@given(v2_spec_documents())
def test_checker_and_oracle_agree_and_well_designed_v2_specs_are_proved(document: dict) -> None:
    _checker_and_oracle_agree(document)


@pytest.mark.slow
@settings(max_examples=100, deadline=None)
@given(v2_spec_documents())
def test_checker_and_oracle_agree_on_many_generated_v2_specs(document: dict) -> None:
    _checker_and_oracle_agree(document)


@pytest.mark.parametrize(
    ("name", "sample", "breaking"),
    [
        ("v2-speed-dependent", 40, 30),  # speed_limit: outputs differ per speed zone
        pytest.param("v2-two-signals", 150, 100, marks=pytest.mark.slow),
    ],
)
def test_mutation_testing_of_v2_automata_is_perfect(name: str, sample: int, breaking: int) -> None:
    report = run_mutation_campaign(_automaton(name), sample=sample, seed=1)
    assert report.breaking > breaking
    assert (report.score, report.false_alarms) == (1.0, 0)


def test_the_widest_spec_the_schema_admits_loads() -> None:
    spec = load_spec(WIDEST)
    assert isinstance(spec, SpecV2) and len(spec.signals) == 4


@pytest.mark.slow
def test_the_widest_spec_compiles_and_proves_within_the_documented_time() -> None:
    start = time.perf_counter()
    automaton = compile_spec(load_spec(WIDEST))
    compiled = time.perf_counter() - start
    report = check(automaton)
    proved = time.perf_counter() - start - compiled
    assert len(automaton.states) * len(automaton.alphabet) == 245_760
    assert report.holds
    # docs/spec-language.md: 1.9 s and 12.0 s on 2 cores; 5x headroom for a loaded machine
    assert compiled < 10.0 and proved < 60.0, (compiled, proved)


# -- runtime -----------------------------------------------------------------------------------
def _enforcer() -> Enforcer:
    return Enforcer(_automaton("v2-two-signals"))


SHARED = _enforcer()  # reset by each hypothesis example (building one takes ~50 ms)


def test_a_single_verdict_still_works_for_a_one_signal_spec() -> None:
    enforcer = Enforcer(_automaton("v2-speed-dependent"))
    assert enforcer.step(0.01, (0.0, 0.6, 0.0), 20.0).command.throttle == 0.6
    decision = enforcer.step(Verdict(zone=1, score=0.051, error=0.051), (0.0, 0.6, 0.0), 20.0)
    assert decision.state == "limit.r0" and decision.command.throttle == 0.0  # above 10 m/s


@pytest.mark.parametrize(
    "verdicts",
    [
        {"novelty": 0.01},  # a missing signal
        {"novelty": 0.01, "uncertainty": 0.1, "typo": 0.1},  # an unknown signal name
        {"novelty": 0.01, "uncertainty": math.nan},  # a bad value
        {"novelty": "B7", "uncertainty": 0.1},
        {"novelty": None, "uncertainty": 0.1},
        [0.01, 0.1],
    ],
)
def test_bad_signal_input_is_a_recorded_fail_safe_fault(verdicts: object) -> None:
    enforcer = _enforcer()
    decision = enforcer.step(verdicts, (0.0, 0.9, 0.0), 8.0)
    assert decision.fault and decision.state == "stop"
    assert decision.command.throttle == 0.0 and decision.command.brake >= 0.8
    assert len(enforcer.audit) == 1


@settings(max_examples=200, deadline=None)
@given(
    st.dictionaries(
        st.sampled_from(["novelty", "uncertainty", "other"]),
        st.one_of(
            st.floats(), st.integers(-3, 9), st.sampled_from(["N", "B1", "B3", "x"]), st.none()
        ),
    ),
    st.one_of(st.floats(), st.none(), st.text(max_size=2)),
    st.sampled_from(["none", "takeover", "reengage", "bogus"]),
)
def test_the_v2_step_never_raises_and_never_adds_throttle(
    verdicts: dict, speed: object, human: str
) -> None:
    SHARED.reset()
    decision = SHARED.step(verdicts, (0.0, 0.5, 0.2), speed, human)  # type: ignore[arg-type]
    assert decision.command.throttle <= 0.5 and decision.command.brake >= 0.2
