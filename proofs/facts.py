"""Per-symbol and per-spec facts: what the prover reads from the spec.

Every property of the catalogue is decided from these facts, read from the spec's own
semantics (triggers, fault bands, actions), never from the machine's edges:

* per symbol — the *demanded* level (highest trigger that holds, a faulted signal read as its
  fault band, a fault raising it to ``fault_level``), nominal (every signal N, no fault),
  anomalous (some level is demanded), fault, stopped, human event, top (the top level is
  demanded), danger (top demanded or faulted), no_heal (the first level's ``heal_unless``
  holds: v1's warning cut B1+), context (the speed zone edits may depend on), decisive (the
  decisive signal that is alone at its top band on it, or ``""``);
* per spec — the level names and actions, the declared edit of a level in a symbol's context,
  the brake edit (throttle 0, the top level's brake floor but at least the absolute
  :data:`~deepguard.specs.MIN_EMERGENCY_BRAKE`), the self-healing bound, states and forget
  window, the recovery bound of every recovering level, the top state, whether the top level
  disengages, what every level protects and every signal decides;
* the facts of the ``resume`` rule, if any (:mod:`~deepguard.proofs.facts_resume`).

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

from deepguard.enforcer import Automaton, Edit
from deepguard.specs import BUILTIN_ACTIONS, MIN_EMERGENCY_BRAKE, action_restriction, holds

from .facts_resume import ResumeFacts, resume_facts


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
    decisive: str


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
    heal_states: frozenset[str]
    heal_forget: int
    recover: dict[int, int]
    top_state: str
    disengages: bool
    fault_rule: str
    protects: tuple[frozenset[str], ...]
    decides: dict[str, tuple[str, ...]]
    #: the facts of the spec's ``resume`` rule (``None``: it has none)
    resume: ResumeFacts | None = None

    @property
    def top(self) -> int:
        """Number of the top level."""
        return len(self.level_names)


def guard_facts(automaton: Automaton) -> GuardFacts:
    """The facts of an automaton, read from its spec (not from its edges)."""
    from deepguard.enforcer.compiler import demanded_levels, heal_state_names, read_bands

    a = automaton
    spec = a.spec
    top = len(spec.levels)
    demand = demanded_levels(spec, a.alphabet)  # the spec's semantics, not the machine's edges
    skip_heal = spec.heal_unless()
    decisive_tops = tuple(  # (name, top band) of every signal, name "" when advisory
        (name if spec.decided(name) else "", len(signal.cuts))
        for name, signal in spec.signals.items()
    )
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
            no_heal=skip_heal is not None and holds(skip_heal, read_bands(spec, sym), sym.speed),
            context=sym.speed,
            decisive=_decisive_alone(decisive_tops, sym),
        )
        for sym, d in zip(a.alphabet, demand)
    )
    n_speeds = len(spec.speed_cuts) + 1
    edits = {
        (n, z): Edit(*action_restriction(spec, lv.actions, z))
        for n, lv in enumerate(spec.levels, 1)
        for z in range(n_speeds)
    }
    return GuardFacts(
        symbols=symbols,
        band_pairs=_band_pairs(a),
        plain_key=tuple(
            (s.fault, s.human != "none", s.stopped, s.human, sum(s.bands), i)
            for i, s in enumerate(a.alphabet)
        ),
        level_names=tuple(lv.name for lv in spec.levels),
        level_actions=tuple(lv.actions for lv in spec.levels),
        declared=lambda number, sym: edits[number, a.alphabet[sym].speed],
        brake=Edit(max_throttle=0.0, min_brake=_brake_floor(spec, edits, top, n_speeds)),
        heal_bound=spec.heal_steps(),
        heal_states=frozenset(heal_state_names(spec)),
        heal_forget=spec.heal_forget(),
        recover={n: bound for n in range(1, top) if (bound := spec.recover_bound(n)) is not None},
        top_state=spec.levels[-1].name,
        disengages="safe_disengagement" in spec.levels[-1].actions,
        fault_rule=_fault_rule(spec),
        protects=(frozenset(), *(frozenset(lv.protects) for lv in spec.levels)),
        decides={name: spec.decided(name) for name in spec.signal_names},
        resume=resume_facts(a, demand),
    )


def _decisive_alone(decisive_tops: tuple[tuple[str, int], ...], sym: Any) -> str:
    """The decisive signal alone at its top band on ``sym`` (every other signal N, no fault,
    no human event), or ``""``; ``decisive_tops``: (name or ``""``, top band) per signal."""
    if sym.human != "none" or any(sym.faults):
        return ""
    raised = [k for k, band in enumerate(sym.bands) if band]
    if len(raised) != 1:
        return ""
    name, top = decisive_tops[raised[0]]
    return name if sym.bands[raised[0]] == top else ""


def _band_pairs(a: Automaton) -> tuple[tuple[int, int], ...]:
    """Symbol pairs (low, high) of the product order's covering steps: one signal one band
    higher, or the speed one zone higher, all else equal."""
    index = {sym: i for i, sym in enumerate(a.alphabet)}
    pairs = []
    for i, sym in enumerate(a.alphabet):
        for k, zones in enumerate(a.signal_zones):
            if not sym.faults[k] and sym.bands[k] + 1 < len(zones):
                bands = sym.bands[:k] + (sym.bands[k] + 1,) + sym.bands[k + 1 :]
                pairs.append((i, index[sym._replace(bands=bands)]))
        if sym.speed < len(a.speed_cuts):
            pairs.append((i, index[sym._replace(speed=sym.speed + 1)]))
    return tuple(pairs)


def _brake_floor(spec: Any, edits: dict[tuple[int, int], Edit], top: int, n_speeds: int) -> float:
    """The brake floor the top level must hold: its own in every speed zone, or — when it asks
    for none — the spec's ``emergency_brake`` (a top level that does not brake is a violation,
    not a vacuous check); never below the absolute :data:`MIN_EMERGENCY_BRAKE`."""
    floor = min(edits[top, z].min_brake for z in range(n_speeds))
    if floor <= 0.0:
        brake = spec.action("emergency_brake")
        if brake is not None and brake.min_brake > 0:
            floor = brake.min_brake
        else:
            floor = float(BUILTIN_ACTIONS["emergency_brake"]["min_brake"])
    return max(floor, MIN_EMERGENCY_BRAKE)


def _fault_rule(spec: Any) -> str:
    """How a fault is read, in words (for messages)."""
    bands = ", ".join(
        f"{name}: {signal.zones[signal.fault_zone]}" for name, signal in spec.signals.items()
    )
    floor = spec.fault_level_number
    level = spec.levels[floor - 1].name if floor else "none"
    return f"fault_band {bands}; fault_level: {level}"
