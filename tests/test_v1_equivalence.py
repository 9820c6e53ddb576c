"""The v1 front end: every v1 automaton compiled before the one-model change (exported in
``tests/fixtures/v1-automata``) is equivalent to the one compiled now from the same document.

Equivalence is a bisimulation from the initial states under the input map of the runtime: a
v1 symbol (zone, stopped, human, fault) is read now as the ``novelty`` band ``zone`` — or as a
faulted ``novelty`` when the step is faulted and ``zone`` is at or below the fault band (the
more restrictive of the two, as v1's ``max(zone, fault band)``) — in speed zone 0 (stopped) or
1 (moving). For a spec with overrides, the fault symbols with a band above N (from a faulted
command, speed or human event, never from the monitor) are left out: a v1 override could tell
them from v1's monitor fault (N, fault) or from the band itself, which the one model reads them
as. Every reachable pair must give the same edit on every symbol; the state names must
correspond one to one (the translated machine keeps v1's names; a level that never recovers
is one latched state ``L2`` for v1's ``L2.r0``).

One difference is by design (issue 19): v1 forgot the self-healing count on the first calm
step (``L1.heal3`` -> ``NOMINAL``), the one model keeps it until ``recover_after`` calm steps
have passed (``L1.heal3`` -> ``L1.heal3.c1``; a monitor fault read as N keeps ``L1.heal3``).
Both output the identity on that step (checked);
the runs that continue from such a pair are left out, and ``bounded_healing`` judges them.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from deepguard.enforcer import Edit, compile_spec, symbol_index
from deepguard.specs import SpecV1, to_guard_spec

FIXTURES = sorted(Path(__file__).parent.joinpath("fixtures", "v1-automata").glob("*.json"))
HUMAN = {"none": 0, "takeover": 1, "reengage": 2}


def _v1_demands_nothing_above_n(doc: SpecV1) -> bool:
    from deepguard.specs.v1_front_end import v1_zone_levels

    return any(level == 0 for level in v1_zone_levels(doc)[1:])


def _new_symbol(old: list, fault_zone: int, n_zones: int) -> int:
    zone, stopped, human, fault = old
    value = n_zones if fault and zone <= fault_zone else zone
    return symbol_index((value,), (n_zones + 1,), 0 if stopped else 1, 2, HUMAN[human])


def _keeps_healing_count(old: str, new: str) -> bool:
    """v1 forgot the self-healing count here; the one model still counts calm steps."""
    return old == "NOMINAL" and ".heal" in new


def bisimulation(fixture: dict) -> dict[str, str]:
    """The state correspondence old -> new; fails the test on the first difference."""
    doc = SpecV1.model_validate(fixture["spec"])
    new = compile_spec(to_guard_spec(doc))
    table = new.table
    zones = fixture["zones"]
    assert list(new.signal_zones[0]) == zones
    fault_zone = zones.index(doc.timing.fault_band)
    overrides = bool(doc.overrides)
    old_names = [s[0] for s in fixture["states"]]
    new_names = [s.name for s in new.states]
    old_edits = [Edit(*e) for e in fixture["edits"]]
    start = (old_names.index("NOMINAL"), new.state_index("NOMINAL"))
    seen, todo, names = {start}, [start], {}
    while todo:
        old_state, new_state = todo.pop()
        previous = names.setdefault(old_names[old_state], new_names[new_state])
        assert previous == new_names[new_state], (old_names[old_state], previous)
        for a, symbol in enumerate(fixture["alphabet"]):
            if overrides and symbol[3] and symbol[0] > 0:
                continue  # an override could tell these from (N, fault) or from the band
            b = _new_symbol(symbol, fault_zone, len(zones))
            old_edit = old_edits[fixture["output"][old_state][a]]
            new_edit = table.edits[table.output[new_state][b]]
            where = f"{old_names[old_state]} on {symbol}"
            assert old_edit == new_edit, f"{fixture['name']}: {where}: {old_edit} != {new_edit}"
            pair = (fixture["next_state"][old_state][a], table.next_state[new_state][b])
            if _keeps_healing_count(old_names[pair[0]], new_names[pair[1]]):
                continue
            if pair not in seen:
                seen.add(pair)
                todo.append(pair)
    return names


@pytest.mark.parametrize("path", FIXTURES, ids=[p.stem for p in FIXTURES])
def test_v1_automaton_is_equivalent_to_the_one_before_the_change(path: Path) -> None:
    fixture = json.loads(path.read_text())
    doc = SpecV1.model_validate(fixture["spec"])
    if _v1_demands_nothing_above_n(doc):
        pytest.skip("a band above N demands no level: re-engaging there differs (documented)")
    names = bisimulation(fixture)
    # a v1 level without self_healing never recovers: one latched state "L2" for "L2.r0", ...
    renamed = {old: new for old, new in names.items() if old != new}
    assert all(old.startswith(f"{new}.r") for old, new in renamed.items()), renamed


def test_the_fixtures_cover_the_shipped_and_example_v1_specs() -> None:
    stems = {p.stem for p in FIXTURES}
    assert {"deepguard", "deepguard-calibrated", "broken-never-hands-over"} <= stems
    assert sum(s.startswith("generated-") for s in stems) >= 50
