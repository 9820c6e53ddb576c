"""The independent oracle (issue 18 item 6): it reads the spec itself, judges every property of
the catalogue (or names those it does not), and agrees with the checker.

Agreement is checked on every shipped and example spec (the broken ones included), on
generated v2 specs that may break anything, and the core-model fields of issue 18 item 1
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
from deepguard.proofs.oracle import NOT_JUDGED, OracleReport
from deepguard.proofs.oracle_judges import JUDGES
from deepguard.proofs.oracle_reading import (
    fault_band_index,
    fault_floor,
    heal_unless,
    parse_condition,
    read_guard_spec,
)
from deepguard.proofs.strategies import v2_spec_documents
from deepguard.specs import SpecError, SpecV2, load_spec

ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "specs").glob("*.yaml")) + sorted(
    p for p in (ROOT / "examples" / "specs").glob("*.yaml") if p.stem != "malformed"
)
ORACLE_MODULES = sorted((ROOT / "proofs").glob("oracle*.py"))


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


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(any_v2_documents())
def test_the_oracle_agrees_with_the_checker_on_generated_v2_specs(document: dict) -> None:
    try:
        spec = SpecV2.model_validate(document)
    except (SpecError, ValueError):
        assume(False)
    _agree(compile_spec(spec))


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
