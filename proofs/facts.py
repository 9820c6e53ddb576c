"""Per-symbol and per-spec facts: the one place where v1 and v2 machines differ for the prover.

Every property of the catalogue is decided from these facts, so the same property code decides
a v1 machine (one score, three levels) and a v2 machine (several signals, any levels):

* per symbol — the *demanded* level (highest trigger that holds, after the fault mapping),
  nominal (every signal N, no fault), anomalous (v1: the band after the fault mapping is above
  N; v2: some level is demanded), fault, stopped, human event, top (the top level is demanded),
  danger (top demanded or faulted), no_heal (v1: the warn zone B1+), context (the speed zone
  edits may depend on: v2 only);
* per spec — the level names and actions, the declared edit of a level in a symbol's context,
  the brake edit (throttle 0, the top level's brake floor), the self-healing bound, the
  recovery bound of every recovering level, the top state, whether the top level disengages.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> f = guard_facts(compile_spec(load_spec(shipped_spec_path())))
>>> f.level_names, f.top_state, f.recover, f.symbols[12].demand
(('L1', 'L2', 'L3'), 'L3', {1: 25, 2: 25}, 1)
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

from deepguard.enforcer import IDENTITY, Automaton, Edit
from deepguard.specs import WARN_ZONE, SpecV2

_RANK = {"N": 0, "B1": 1, WARN_ZONE: 1, "B2": 2, "B3": 3}


class SymbolFacts(NamedTuple):
    """What the prover needs to know about one input symbol."""

    demand: int
    nominal: bool
    anomalous: bool
    fault: bool
    stopped: bool
    human: str
    top: bool
    danger: bool
    no_heal: bool
    context: int


@dataclass(frozen=True)
class GuardFacts:
    """The facts of one automaton (see the module docstring)."""

    symbols: tuple[SymbolFacts, ...]
    band_pairs: tuple[tuple[int, int], ...]
    plain_key: tuple[tuple[Any, ...], ...]
    level_names: tuple[str, ...]
    level_actions: tuple[tuple[str, ...], ...]
    declared: Callable[[int, int], Edit]
    brake: Edit
    heal_bound: int
    recover: dict[int, int]
    top_state: str
    disengages: bool
    fault_rule: str

    @property
    def top(self) -> int:
        """Number of the top level."""
        return len(self.level_names)


def guard_facts(automaton: Automaton) -> GuardFacts:
    """The facts of a v1 or v2 automaton."""
    if isinstance(automaton.spec, SpecV2):
        return _facts_v2(automaton)
    return _facts_v1(automaton)


def v1_declared_edit(spec: Any, number: int) -> Edit:
    """The least edit v1 level ``number``'s actions ask for (warning, throttle cap, brake)."""
    level = spec.levels.by_number(number)
    edit = IDENTITY
    if "lane_departure_warning" in level.actions:
        edit = edit.join(Edit(warning=True))
    for action in ("speed_reduction", "emergency_brake"):
        if action in level.actions:
            p = getattr(spec.actions, action)
            edit = edit.join(Edit(max_throttle=p.max_throttle, min_brake=p.min_brake))
    return edit


def _facts_v1(a: Automaton) -> GuardFacts:
    spec = a.spec
    levels = spec.levels
    top_zone = len(a.zones) - 1
    triggers = [(n, _RANK[levels.by_number(n).trigger]) for n in (1, 2, 3)]
    required = [
        max((n for n, rank in triggers if rank <= _RANK[zone]), default=0) for zone in a.zones
    ]
    symbols = []
    for sym in a.alphabet:
        eff = a.effective_zone(sym)
        symbols.append(
            SymbolFacts(
                demand=required[eff],
                nominal=sym.zone == 0 and not sym.fault,
                anomalous=eff > 0,
                fault=sym.fault,
                stopped=sym.stopped,
                human=sym.human,
                top=eff == top_zone,
                danger=sym.zone == top_zone or sym.fault,
                no_heal=a.zones[eff] == WARN_ZONE,
                context=0,
            )
        )
    n = len(a.alphabet)
    alphabet = a.alphabet
    pairs = tuple(
        (low, high)
        for low in range(n)
        for high in range(low + 1, n)
        if alphabet[low].zone < alphabet[high].zone and alphabet[low][1:] == alphabet[high][1:]
    )
    declared = {k: v1_declared_edit(spec, k) for k in (1, 2, 3)}
    return GuardFacts(
        symbols=tuple(symbols),
        band_pairs=pairs,
        plain_key=tuple((s.fault, s.human != "none", s.stopped, s.human, s.zone) for s in alphabet),
        level_names=("L1", "L2", "L3"),
        level_actions=tuple(levels.by_number(k).actions for k in (1, 2, 3)),
        declared=lambda number, _sym: declared[number],
        brake=Edit(max_throttle=0.0, min_brake=spec.actions.emergency_brake.min_brake),
        heal_bound=spec.timing.warning_after,
        recover={1: spec.timing.recover_after, 2: spec.timing.recover_after},
        top_state="L3",
        disengages="safe_disengagement" in levels.L3.actions,
        fault_rule=f"fault_band: {spec.timing.fault_band}",
    )


def _facts_v2(a: Any) -> GuardFacts:
    from deepguard.enforcer.compiler_v2 import demanded_levels
    from deepguard.specs.v2 import action_restriction

    spec: SpecV2 = a.spec
    top = len(spec.levels)
    demand = demanded_levels(spec, a.alphabet)  # the spec's semantics, not the machine's edges
    symbols = tuple(
        SymbolFacts(
            demand=d,
            nominal=not sym.fault and not any(sym.bands),
            anomalous=d > 0,
            fault=sym.fault,
            stopped=sym.stopped,
            human=sym.human,
            top=d == top,
            danger=d == top or sym.fault,
            no_heal=False,
            context=sym.speed,
        )
        for sym, d in zip(a.alphabet, demand)
    )
    index = {sym: i for i, sym in enumerate(a.alphabet)}
    pairs = []
    for i, sym in enumerate(a.alphabet):  # one signal one band higher, all else equal
        for k, zones in enumerate(a.signal_zones):
            if not sym.faults[k] and sym.bands[k] + 1 < len(zones):
                bands = sym.bands[:k] + (sym.bands[k] + 1,) + sym.bands[k + 1 :]
                pairs.append((i, index[sym._replace(bands=bands)]))
    n_speeds = len(spec.speed_cuts) + 1
    edits = {
        (n, z): Edit(*action_restriction(spec, lv.actions, z))
        for n, lv in enumerate(spec.levels, 1)
        for z in range(n_speeds)
    }
    floor = min(edits[top, z].min_brake for z in range(n_speeds))
    heal = spec.timing.warning_after if "self_healing" in spec.levels[0].actions else 0
    return GuardFacts(
        symbols=symbols,
        band_pairs=tuple(pairs),
        plain_key=tuple(
            (s.fault, s.human != "none", s.stopped, s.human, sum(s.bands), i)
            for i, s in enumerate(a.alphabet)
        ),
        level_names=tuple(lv.name for lv in spec.levels),
        level_actions=tuple(lv.actions for lv in spec.levels),
        declared=lambda number, sym: edits[number, a.alphabet[sym].speed],
        brake=Edit(max_throttle=0.0, min_brake=floor),
        heal_bound=heal,
        recover={
            n: lv.recover_after or spec.timing.recover_after
            for n, lv in enumerate(spec.levels[:-1], 1)
            if not lv.latched
        },
        top_state=spec.levels[-1].name,
        disengages="safe_disengagement" in spec.levels[-1].actions,
        fault_rule=f"fault_level: {spec.levels[spec.fault_level_number - 1].name}",
    )
