"""The independent oracle (issue 18 item 6): it reads the spec itself, judges every property of
the catalogue (or names those it does not), and agrees with the checker.

Agreement is checked on every shipped and example spec (the broken ones included), on the
unsafe and unusual corpora of issue 19 (``tests/fixtures``), on generated v2 specs that may
break anything, on generated specs that exercise the properties of issue 19 (signal roles, what
levels protect, weak brakes, short dwell, hand-over actions, measured cuts, hand-written exits)
and on single-point mutants of them, and the core-model fields of issue 18 item 1
(``Signal.fault_band``, ``fault_level: NOMINAL``, ``SIGNAL < BAND``, ``heal_unless``) are read
by the oracle before the model has them.
"""

from __future__ import annotations

import ast
import copy
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from deepguard.enforcer import Automaton, compile_spec
from deepguard.proofs import PROPERTY_IDS, Oracle, check
from deepguard.proofs.mutation import enumerate_mutants, judge_mutant
from deepguard.proofs.oracle import NOT_JUDGED, OracleReport
from deepguard.proofs.oracle_judges import JUDGES
from deepguard.proofs.oracle_reading import (
    fault_band_index,
    fault_floor,
    heal_unless,
    parse_condition,
    read_guard_spec,
)
from deepguard.proofs.oracle_spec import ABSOLUTE_BRAKE_FLOOR, BRAKE_DWELL_S, STOP_SPEED_CEILING
from deepguard.proofs.strategies import v2_spec_documents
from deepguard.specs import (
    MAX_STOP_SPEED,
    MIN_BRAKE_DWELL_S,
    MIN_EMERGENCY_BRAKE,
    SpecError,
    SpecV2,
    load_spec,
)

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "specs").glob("*.yaml")) + sorted(
    p for p in (ROOT / "examples" / "specs").glob("*.yaml") if p.stem != "malformed"
)
ORACLE_MODULES = sorted((ROOT / "proofs").glob("oracle*.py"))
#: the corpora of issue 19: unsafe specs (each rejected) and unusual valid ones (each proved)
CORPUS = sorted((ROOT / "tests" / "fixtures" / "unsafe-specs").glob("*.yaml")) + sorted(
    (ROOT / "tests" / "fixtures" / "unusual-specs").glob("*.yaml")
)


def _judge(automaton: Automaton) -> OracleReport:
    table = automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    return Oracle(automaton).judge(table.next_state, edits)


def _agree(automaton: Automaton) -> OracleReport:
    report = _judge(automaton)
    assert set(report.violated) == set(check(automaton).violated)
    return report


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_the_oracle_agrees_with_the_checker_on_every_shipped_and_example_spec(path: Path) -> None:
    report = _agree(compile_spec(load_spec(path)))
    assert report.judged == PROPERTY_IDS and report.not_judged == {}
    if path.stem.startswith("broken-"):
        assert report.violated  # and the same properties as the checker (above)


@pytest.mark.parametrize("path", CORPUS, ids=lambda p: f"{p.parent.name}/{p.stem}")
def test_the_oracle_agrees_with_the_checker_on_the_unsafe_and_unusual_corpora(path: Path) -> None:
    report = _agree(compile_spec(load_spec(path)))
    assert bool(report.violated) == (path.parent.name == "unsafe-specs")


def test_the_oracle_judges_every_property_of_the_catalogue() -> None:
    assert tuple(JUDGES) == PROPERTY_IDS
    assert NOT_JUDGED == {}


def test_a_table_that_is_not_total_names_the_properties_it_could_not_judge(
    paper_automaton: Automaton,
) -> None:
    table = paper_automaton.table
    edits = [[table.edits[o] for o in row] for row in table.output]
    next_state = [list(row) for row in table.next_state]
    next_state[3] = next_state[3][:-1]  # one state lacks its last symbol
    report = Oracle(paper_automaton).judge(next_state, edits)
    assert report.violated == {"determinism_totality"}
    assert set(report.not_judged) == set(PROPERTY_IDS) - {"determinism_totality"}
    assert all("not total" in why for why in report.not_judged.values())


def test_the_oracle_reads_neither_the_checker_nor_the_compiler() -> None:
    forbidden_modules = ("facts", "properties", "checker", "machine", "compiler", "compiler_v2")
    forbidden_names = {"holds", "compile_condition", "action_restriction", "demanded_levels"}
    for path in ORACLE_MODULES:
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                module = node.module or ""
                assert module.rsplit(".", 1)[-1] not in forbidden_modules, (path.name, module)
                assert not {a.name for a in node.names} & forbidden_names, (path.name, module)
            if isinstance(node, ast.Attribute):
                assert node.attr not in {"triggers", "demand", "fault_level_number"}, path.name
        assert path.read_text().count("\n") <= 400


# -- generated v2 specs that may break anything ----------------------------------------------
_ACTIONS = ("lane_departure_warning", "speed_reduction", "firm", "slow_to", "self_healing")


@st.composite
def any_v2_documents(draw: st.DrawFn) -> dict[str, Any]:
    """A v2 document from :func:`v2_spec_documents` with some of its design broken: any action
    sets below the top, a fault level anywhere, levels swapped or latched."""
    document = copy.deepcopy(draw(v2_spec_documents()))
    levels = document["levels"]
    for level in levels[:-1]:
        if draw(st.booleans()):
            level["actions"] = draw(st.lists(st.sampled_from(_ACTIONS), min_size=1, unique=True))
    if draw(st.booleans()):
        document["fault_level"] = draw(st.sampled_from([lv["name"] for lv in levels]))
    if draw(st.booleans()) and len(levels) > 2:
        levels[0]["trigger"], levels[1]["trigger"] = levels[1]["trigger"], levels[0]["trigger"]
    if draw(st.booleans()):
        levels[-1]["actions"] = [a for a in levels[-1]["actions"] if a != "safe_disengagement"]
    return document


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_v2_documents())
def test_the_oracle_agrees_with_the_checker_on_generated_v2_specs(document: dict) -> None:
    try:
        spec = SpecV2.model_validate(document)
    except (SpecError, ValueError):
        assume(False)
    _agree(compile_spec(spec))


# -- generated specs that exercise the properties of issue 19 --------------------------------
_REQUIREMENTS = {
    "R": {"kind": "no_collision", "max_wheels_off_road": 2},
    "L": {"kind": "lane_keeping", "max_cross_track_error": 2.0},
}
#: extra actions: a weak brake, a hand-over request, one that changes nothing
_EXTRA_ACTIONS = ("weak", "ask_human", "still")
#: hand-written exits (level names of v2_spec_documents: l1 ... top)
_EXITS = (
    {"from": "MANUAL", "to": "l1", "human": "reengage"},
    {"from": "MANUAL", "to": "NOMINAL"},
    {"from": "top", "to": "l1"},
    {"from": "top", "to": "NOMINAL", "human": "reengage"},
    {"from": "DISENGAGED", "to": "NOMINAL"},
    {"from": "l1", "to": "top", "human": "reengage", "stopped": False},
)


def _pick(draw: st.DrawFn, options: Any) -> Any:
    return draw(st.sampled_from(options))


def _draw_roles(draw: st.DrawFn, document: dict[str, Any]) -> None:
    """Signal roles, what each signal decides and measures, what each level protects."""
    for signal in document["signals"].values():
        signal["role"] = _pick(draw, ["decisive", "decisive", "advisory"])
        if signal["role"] == "decisive" and draw(st.booleans()):
            signal["decides"] = draw(st.lists(st.sampled_from(["R", "L"]), min_size=1, unique=True))
        if draw(st.integers(0, 2)) == 0:
            signal["measures"] = _pick(draw, ["R", "L"])
    for level in document["levels"]:
        level["protects"] = draw(st.lists(st.sampled_from(["R", "L"]), min_size=1, unique=True))


def _draw_actions(draw: st.DrawFn, document: dict[str, Any]) -> None:
    """Weak or redefined brakes, hand-over requests and actions that change nothing."""
    actions, levels = document["actions"], document["levels"]
    actions["weak"] = {"max_throttle": 0.0, "min_brake": _pick(draw, [0.2, 0.5, 0.9])}
    actions["ask_human"] = {"handover": True, "max_throttle": _pick(draw, [0.0, 1.0])}
    actions["still"] = {"max_throttle": 1.0}
    if draw(st.integers(0, 3)) == 0:
        actions["emergency_brake"] = {
            "max_throttle": _pick(draw, [0.0, 0.1]),
            "min_brake": _pick(draw, [0.0, 0.3, 0.8]),
        }
    top = levels[-1]
    if draw(st.integers(0, 2)) == 0:
        top["actions"] = [
            "weak" if a == "emergency_brake" else a for a in top["actions"] if a != "weak"
        ]
    for level in levels:
        if draw(st.integers(0, 3)) == 0:
            extra = _pick(draw, _EXTRA_ACTIONS)
            level["actions"] = [a for a in level["actions"] if a != extra] + [extra]


def _draw_timing(draw: st.DrawFn, document: dict[str, Any]) -> None:
    """Short or long dwell at any frame rate, a latched first level, a laxer stop speed."""
    document["timing"].update(
        recover_after=draw(st.integers(1, 12)), fps=_pick(draw, [10.0, 20.0, 50.0])
    )
    first = document["levels"][0]
    first.pop("latched", None)
    shape = _pick(draw, ["default", "own", "latched"])
    if shape == "own":
        first["recover_after"] = draw(st.integers(1, 12))
    elif shape == "latched":
        first["latched"] = True
    document["vehicle"]["stop_speed"] = _pick(draw, [0.5, 0.5, 1.0, 1.5])


@st.composite
def issue19_documents(draw: st.DrawFn) -> dict[str, Any]:
    """A v2 document from :func:`v2_spec_documents` with the fields of issue 19 drawn: signal
    roles, ``decides``, ``measures`` and ``protects`` (:func:`_draw_roles`), weak brakes and
    hand-over actions (:func:`_draw_actions`), dwell and stop speed (:func:`_draw_timing`), a
    fault level, a ``heal_unless`` and one hand-written exit (:data:`_EXITS`)."""
    document = copy.deepcopy(draw(v2_spec_documents()))
    document["requirements"] = copy.deepcopy(_REQUIREMENTS)
    _draw_roles(draw, document)
    _draw_actions(draw, document)
    _draw_timing(draw, document)
    levels = document["levels"]
    if draw(st.booleans()):
        document["fault_level"] = _pick(draw, ["NOMINAL", *[lv["name"] for lv in levels]])
    if draw(st.integers(0, 3)) == 0:
        name, signal = next(iter(document["signals"].items()))
        levels[0]["heal_unless"] = f"{name} >= {_pick(draw, sorted(signal['cuts']))}"
    if draw(st.booleans()):
        document["overrides"] = [dict(_pick(draw, _EXITS))]
    return document


def _issue19_automaton(document: dict[str, Any]) -> Automaton:
    try:
        return compile_spec(SpecV2.model_validate(document))
    except (SpecError, ValueError):  # e.g. an exit from DISENGAGED, which this spec lacks
        assume(False)
        raise


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(issue19_documents())
def test_the_oracle_agrees_with_the_checker_on_the_properties_of_issue_19(document: dict) -> None:
    _agree(_issue19_automaton(document))


@settings(max_examples=3, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(issue19_documents(), st.randoms(use_true_random=False))
def test_the_oracle_agrees_with_the_checker_on_mutants_of_drawn_specs(
    document: dict, rng: Any
) -> None:
    automaton = _issue19_automaton(document)
    mutants = list(enumerate_mutants(automaton))
    for mutant in rng.sample(mutants, min(4, len(mutants))):
        checker, by_oracle = judge_mutant(automaton, mutant)
        assert checker == by_oracle, mutant


def test_the_oracle_holds_the_floors_the_catalogue_states() -> None:
    # its own numbers, from the catalogue's sentences; the spec language's must be the same
    assert (ABSOLUTE_BRAKE_FLOOR, STOP_SPEED_CEILING, BRAKE_DWELL_S) == (
        MIN_EMERGENCY_BRAKE,
        MAX_STOP_SPEED,
        MIN_BRAKE_DWELL_S,
    )


# -- the core-model fields of issue 18 item 1 ------------------------------------------------
class _With:
    """A spec-model object with some fields added (the core model does not have them yet)."""

    def __init__(self, base: Any, **fields: Any) -> None:
        self._base = base
        self.__dict__.update(fields)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._base, name)


def test_core_model_fields_default_to_todays_semantics() -> None:
    spec = load_spec(ROOT / "examples" / "specs" / "v2-two-signals.yaml")
    signal = next(iter(spec.signals.values()))
    assert fault_band_index(signal) == len(signal.cuts)
    assert fault_floor(spec) == len(spec.levels)
    assert heal_unless(spec.levels[0]) is None
    assert fault_band_index(_With(signal, fault_band="N")) == 0
    assert fault_floor(_With(spec, fault_level="NOMINAL")) == 0


def test_a_fault_read_as_a_low_band_and_no_fault_floor_demand_only_what_triggers_ask() -> None:
    automaton = compile_spec(load_spec(ROOT / "examples" / "specs" / "v2-speed-dependent.yaml"))
    spec = automaton.spec
    (name, signal), *_ = spec.signals.items()
    first = _With(spec.levels[0], heal_unless="novelty >= B2")
    changed = _With(
        spec,
        signals={name: _With(signal, fault_band="N")},
        fault_level="NOMINAL",
        levels=(first, *spec.levels[1:]),
    )
    reading = read_guard_spec(SimpleNamespace(spec=changed, alphabet=automaton.alphabet))
    today = read_guard_spec(automaton)
    for i, symbol in enumerate(automaton.alphabet):
        if symbol.fault:  # today a fault demands the top level; now what band N asks: none
            assert (today.demanded_level[i], reading.demanded_level[i]) == (3, 0)
        else:
            assert reading.demanded_level[i] == today.demanded_level[i]
        assert reading.heal_forbidden[i] == (not symbol.fault and symbol.bands[0] >= 2)
        assert not today.heal_forbidden[i]


def test_a_band_below_atom_is_read() -> None:
    below = parse_condition("x < B2", {"x": ("N", "B1", "B2")})
    assert [below(SimpleNamespace(bands={"x": b}, speed=1.0)) for b in range(3)] == [
        True,
        True,
        False,
    ]
    with pytest.raises(ValueError, match="cannot read"):
        parse_condition("x <= B2", {"x": ("N", "B1", "B2")})


def test_the_mutation_summary_names_the_properties_the_oracle_does_not_judge(
    paper_automaton: Automaton,
) -> None:
    from deepguard.proofs import run_mutation_campaign

    report = run_mutation_campaign(paper_automaton, sample=20)
    assert report.oracle_not_judged == {}
    assert "properties the oracle does not judge: none" in report.summary()
