"""Compile a v2 spec (several signals, any number of levels) into an explicit automaton.

The input alphabet is the product: the value of every signal (one of its bands, or *fault*) ×
the speed zone (zone 0 = stopped) × the human event. For each symbol the compiler computes
the *demanded level*: the highest level whose trigger holds, a faulted signal read as its top
band, and any fault demanding at least ``fault_level``. States:

* ``NOMINAL``; ``<first>.heal1 …`` self-healing of the first level (when it lists
  ``self_healing`` and ``timing.warning_after > 0``: its trigger is tolerated that many steps);
* ``<level>.r0 … .r(R-1)`` for every level but the top one (``R = recover_after``;
  ``latched: true`` gives one state ``<level>`` left only by a human event); a symbol that
  demands a higher level escalates at once, one that demands a level ≥ 1 keeps the level and
  resets its counter, a calm symbol (demand 0, no fault) counts towards recovery;
* ``<top>`` (latched), ``DISENGAGED`` (when the top level lists ``safe_disengagement``: entered
  when stopped), ``MANUAL`` — as in v1.

The output on a transition is the edit of its target state *in the symbol's speed zone* (a
``speed_limit`` brakes above its target and caps throttle at or below it), so the machine is
a Mealy machine whose every output is a finite restriction of O.

>>> from deepguard.specs import load_spec
>>> from pathlib import Path
>>> a = compile_v2(load_spec(Path("examples/specs/v2-two-signals.yaml")))
>>> a.describe_symbol(0), len(a.alphabet)
('novelty=N uncertainty=N speed<=0.5', 150)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

from deepguard.specs import HUMAN_EVENTS, SpecV2
from deepguard.specs.v2 import action_restriction, holds

from .automaton import Automaton, StateInfo
from .edits import IDENTITY, Edit


class SymbolV2(NamedTuple):
    """One input letter of a v2 machine: per-signal band and fault, speed zone, human event.

    A faulted signal carries band 0 (its band is unknown; the demand reads it as its top band).
    """

    bands: tuple[int, ...]
    faults: tuple[bool, ...]
    speed: int
    human: str

    @property
    def stopped(self) -> bool:
        """The lowest speed zone (``speed <= vehicle.stop_speed``)."""
        return self.speed == 0

    @property
    def fault(self) -> bool:
        """Some signal is faulted."""
        return any(self.faults)


def make_alphabet_v2(n_bands: tuple[int, ...], n_speeds: int) -> tuple[SymbolV2, ...]:
    """Every symbol, in the mixed-radix order of :func:`symbol_index_v2`.

    >>> len(make_alphabet_v2((3, 2), 2))  # (3 + fault) x (2 + fault) x 2 speeds x 3 events
    72
    """
    values: list[tuple[tuple[int, ...], tuple[bool, ...]]] = [((), ())]
    for n in n_bands:
        values = [
            (b + (v if v < n else 0,), f + (v == n,)) for b, f in values for v in range(n + 1)
        ]
    return tuple(
        SymbolV2(bands, faults, speed, human)
        for bands, faults in values
        for speed in range(n_speeds)
        for human in HUMAN_EVENTS
    )


def symbol_index_v2(
    values: tuple[int, ...], radix: tuple[int, ...], speed: int, n_speeds: int, human: int
) -> int:
    """Index of a symbol: ``values[i]`` is signal i's band, or ``radix[i] - 1`` for a fault.

    >>> symbol_index_v2((0, 0), (4, 3), 0, 2, 0), symbol_index_v2((0, 1), (4, 3), 0, 2, 0)
    (0, 6)
    """
    index = 0
    for value, base in zip(values, radix):
        index = index * base + value
    return (index * n_speeds + speed) * 3 + human


@dataclass(frozen=True)
class AutomatonV2(Automaton):
    """A compiled v2 guard; the same public API as :class:`Automaton` (states, alphabet,
    edges, table, describe_symbol, initial, sha256), with the v2 facts it was built from."""

    signals: tuple[str, ...] = ()
    signal_zones: tuple[tuple[str, ...], ...] = ()
    speed_cuts: tuple[float, ...] = ()
    level_names: tuple[str, ...] = ()
    demand: tuple[int, ...] = ()

    def effective_zone(self, symbol: Any) -> int:  # type: ignore[override]
        """For a v2 symbol: the demanded level (there is no single band)."""
        return self.demand[self.alphabet.index(symbol)]

    def describe_symbol(self, index: int) -> str:
        """``novelty=B2 uncertainty=fault speed>15 takeover``."""
        sym = self.alphabet[index]
        parts = [
            f"{name}={'fault' if fault else zones[band]}"
            for name, zones, band, fault in zip(
                self.signals, self.signal_zones, sym.bands, sym.faults
            )
        ]
        cuts = self.speed_cuts
        speed = (
            f"speed<={cuts[0]:g}"
            if sym.speed == 0
            else (
                f"speed>{cuts[sym.speed - 1]:g}"
                if sym.speed == len(cuts)
                else f"speed={cuts[sym.speed - 1]:g}..{cuts[sym.speed]:g}"
            )
        )
        parts.append(speed)
        if sym.human != "none":
            parts.append(sym.human)
        return " ".join(parts)

    def _body(self, full: bool) -> dict[str, Any]:
        """The v2 JSON form: signals, speed cuts, levels, states, alphabet, transitions."""
        return {
            "spec_version": 2,
            "spec": self.spec.name,
            "initial": self.initial,
            "signals": {n: list(z) for n, z in zip(self.signals, self.signal_zones)},
            "speed_cuts": list(self.speed_cuts),
            "levels": list(self.level_names),
            "states": [s._asdict() for s in self.states],
            "alphabet": [
                {
                    "bands": list(s.bands),
                    "faults": list(s.faults),
                    "speed": s.speed,
                    "human": s.human,
                }
                for s in self.alphabet
            ],
            "demand": list(self.demand),
            "transitions": self._transitions(with_reasons=full),
            **({"spec_sha256": self.spec.sha256()} if full else {}),
        }


def demanded_levels(spec: SpecV2, alphabet: tuple[SymbolV2, ...]) -> tuple[int, ...]:
    """The level every symbol demands (0 = none): highest trigger that holds, a faulted signal
    read as its top band, any fault raising the demand to at least ``fault_level``."""
    triggers = spec.triggers()
    tops = tuple(len(s.cuts) for s in spec.signals.values())
    fault_level = spec.fault_level_number
    result = []
    for sym in alphabet:
        bands = tuple(t if f else b for b, f, t in zip(sym.bands, sym.faults, tops))
        level = max((n for n, c in enumerate(triggers, 1) if holds(c, bands, sym.speed)), default=0)
        result.append(max(level, fault_level) if sym.fault else level)
    return tuple(result)


class _BuilderV2:
    def __init__(self, spec: SpecV2) -> None:
        self.spec = spec
        self.top = len(spec.levels)
        self.names = tuple(lv.name for lv in spec.levels)
        first = spec.levels[0]
        self.heal = (
            spec.timing.warning_after if "self_healing" in first.actions and self.top > 1 else 0
        )
        self.disengages = "safe_disengagement" in spec.levels[-1].actions
        self.recover = {
            n: None if lv.latched else (lv.recover_after or spec.timing.recover_after)
            for n, lv in enumerate(spec.levels[:-1], 1)
        }
        states = [StateInfo("NOMINAL", 0, "auto")]
        states += [StateInfo(f"{first.name}.heal{k}", 1, "auto") for k in range(1, self.heal + 1)]
        for n, bound in self.recover.items():
            name = self.names[n - 1]
            if bound is None:
                states.append(StateInfo(name, n, "auto"))
            else:
                states += [StateInfo(f"{name}.r{k}", n, "auto") for k in range(bound)]
        states.append(StateInfo(self.names[-1], self.top, "auto"))
        if self.disengages:
            states.append(StateInfo("DISENGAGED", self.top, "disengaged"))
        states.append(StateInfo("MANUAL", 0, "manual"))
        self.states = states
        self.level_of = {s.name: s.level for s in states}

    def entry(self, n: int) -> str:
        if n == self.top or self.recover[n] is None:
            return self.names[n - 1]
        return f"{self.names[n - 1]}.r0"

    def target(self, state: StateInfo, demand: int, sym: SymbolV2) -> str:
        name = state.name
        if sym.human == "takeover":
            return "MANUAL"
        if state.mode != "auto":
            return "NOMINAL" if sym.human == "reengage" and demand == 0 else name
        if state.level == self.top:
            return "DISENGAGED" if sym.stopped and self.disengages else name
        healing = ".heal" in name
        if demand >= 1:
            n = max(demand, state.level)
            if n > 1 or not (healing or name == "NOMINAL") or self.heal == 0:
                return self.entry(n)
            k = int(name.rsplit(".heal", 1)[1]) if healing else 0
            return f"{self.names[0]}.heal{k + 1}" if k < self.heal else self.entry(1)
        if name == "NOMINAL" or healing:
            return "NOMINAL"
        bound = self.recover[state.level]
        if bound is None:
            return name
        k = int(name.rsplit(".r", 1)[1]) + 1
        return "NOMINAL" if k >= bound else f"{self.names[state.level - 1]}.r{k}"

    def edit(self, state: StateInfo, speed: int) -> Edit:
        if state.level == 0 or ".heal" in state.name:
            return IDENTITY
        cap, floor, warning, handover = action_restriction(
            self.spec, self.spec.levels[state.level - 1].actions, speed
        )
        return Edit(cap, floor, warning, handover or state.mode == "disengaged")

    def build(self) -> AutomatonV2:
        spec = self.spec
        n_speeds = len(spec.speed_cuts) + 1
        alphabet = make_alphabet_v2(tuple(len(s.cuts) + 1 for s in spec.signals.values()), n_speeds)
        demand = demanded_levels(spec, alphabet)
        edits = {(s.name, z): self.edit(s, z) for s in self.states for z in range(n_speeds)}
        info = {s.name: s for s in self.states}
        edges = []
        for state in self.states:
            for index, sym in enumerate(alphabet):
                dst = self.target(state, demand[index], sym)
                edit = edits[dst, sym.speed]
                edges.append(
                    (state.name, index, dst, edit, self.reason(state, demand[index], dst, edit))
                )
        del info
        return AutomatonV2(
            spec=spec,  # type: ignore[arg-type]
            zones=(),
            zone_level=(),
            fault_zone=0,
            states=tuple(self.states),
            alphabet=alphabet,  # type: ignore[arg-type]
            edges=tuple(edges),
            signals=spec.signal_names,
            signal_zones=tuple(s.zones for s in spec.signals.values()),
            speed_cuts=spec.speed_cuts,
            level_names=self.names,
            demand=demand,
        )

    def reason(self, state: StateInfo, demand: int, dst: str, edit: Edit) -> str:
        asked = self.names[demand - 1] if demand else "none"
        return f"demand {asked}: {state.name} -> {dst}: {edit.describe()}"


def compile_v2(spec: SpecV2) -> AutomatonV2:
    """Compile a validated v2 spec into its :class:`AutomatonV2`."""
    return _BuilderV2(spec).build()
