"""The compiled enforcer: a deterministic, input-complete Mealy machine.

Its input alphabet is the product of every signal's value (one of its bands, or *fault*), the
speed zone (zone 0 = stopped) and the human event. The automaton is held twice: as a networkx
``MultiDiGraph`` (one edge per state × input symbol, keyed by the symbol index; the data
structure of the prover and of the exports) and as a flat table of integers that the runtime
:class:`~deepguard.enforcer.Enforcer` indexes in O(1).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> automaton.initial, len(automaton.alphabet), automaton.describe_symbol(0)
('NOMINAL', 36, 'novelty=N stopped')
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

from deepguard.specs import HUMAN_EVENTS, GuardSpec

from .edits import IDENTITY, Edit
from .errors import EnforcerError

if TYPE_CHECKING:
    import networkx as nx

Mode = Literal["auto", "disengaged", "manual"]


class Symbol(NamedTuple):
    """One input letter: per-signal band and fault, speed zone, human event.

    A faulted signal carries band 0 (its band is unknown; the machine reads its fault band).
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


class StateInfo(NamedTuple):
    """A state: its name, the guard level it enforces (0 = none) and the driving mode."""

    name: str
    level: int
    mode: Mode


def make_alphabet(n_bands: tuple[int, ...], n_speeds: int) -> tuple[Symbol, ...]:
    """Every symbol, in the mixed-radix order of :func:`symbol_index`.

    >>> len(make_alphabet((3, 2), 2))  # (3 + fault) x (2 + fault) x 2 speeds x 3 events
    72
    """
    values: list[tuple[tuple[int, ...], tuple[bool, ...]]] = [((), ())]
    for n in n_bands:
        values = [
            (b + (v if v < n else 0,), f + (v == n,)) for b, f in values for v in range(n + 1)
        ]
    return tuple(
        Symbol(bands, faults, speed, human)
        for bands, faults in values
        for speed in range(n_speeds)
        for human in HUMAN_EVENTS
    )


def symbol_index(
    values: tuple[int, ...], radix: tuple[int, ...], speed: int, n_speeds: int, human: int
) -> int:
    """Index of a symbol: ``values[i]`` is signal i's band, or ``radix[i] - 1`` for a fault.

    >>> symbol_index((0, 0), (4, 3), 0, 2, 0), symbol_index((0, 1), (4, 3), 0, 2, 0)
    (0, 6)
    """
    index = 0
    for value, base in zip(values, radix):
        index = index * base + value
    return (index * n_speeds + speed) * 3 + human


class ProofStamp(NamedTuple):
    """What :func:`deepguard.proofs.prove` found about one automaton: proved or not, the
    properties violated (the first one's message), and the automaton's sha256 it is about."""

    automaton_sha256: str
    proved: bool
    violated: tuple[str, ...] = ()
    message: str = ""


@dataclass(frozen=True)
class Table:
    """The runtime form: ``next_state[s][a]`` and ``output[s][a]`` (an index into ``edits``)."""

    next_state: tuple[tuple[int, ...], ...]
    output: tuple[tuple[int, ...], ...]
    edits: tuple[Edit, ...]
    reasons: tuple[tuple[str, ...], ...]


@dataclass(frozen=True)
class Automaton:
    """A compiled guard: states, alphabet and the transition graph.

    Build one with :func:`~deepguard.enforcer.compile_spec` (or :meth:`from_transitions` for a
    hand-made or mutated machine). ``transitions`` maps ``(state, symbol index)`` to
    ``(target state, edit)``; a missing or extra entry makes the machine non-deterministic or
    partial, which the prover reports (and :attr:`table` refuses).
    """

    spec: GuardSpec
    states: tuple[StateInfo, ...]
    alphabet: tuple[Symbol, ...]
    edges: tuple[tuple[str, int, str, Edit, str], ...]
    signals: tuple[str, ...]
    signal_zones: tuple[tuple[str, ...], ...]
    speed_cuts: tuple[float, ...]
    level_names: tuple[str, ...]
    demand: tuple[int, ...]
    initial: str = "NOMINAL"
    #: the stamp of :func:`deepguard.proofs.prove` (``None``: never checked)
    proof: ProofStamp | None = field(default=None, compare=False, repr=False)
    _index: dict[str, int] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        self._index.update({s.name: i for i, s in enumerate(self.states)})

    # -- views -----------------------------------------------------------------------------
    def state(self, name: str) -> StateInfo:
        """The :class:`StateInfo` called ``name``."""
        try:
            return self.states[self._index[name]]
        except KeyError:
            raise EnforcerError(f"no state {name!r} in this automaton") from None

    def state_index(self, name: str) -> int:
        """Index of state ``name`` in :attr:`states`."""
        self.state(name)
        return self._index[name]

    def describe_symbol(self, index: int) -> str:
        """``novelty=B2 uncertainty=fault speed>15 takeover`` (``novelty=B1 stopped``)."""
        sym = self.alphabet[index]
        parts = [
            f"{name}={'fault' if fault else zones[band]}"
            for name, zones, band, fault in zip(
                self.signals, self.signal_zones, sym.bands, sym.faults
            )
        ]
        speed = self.describe_speed(sym.speed)
        if speed:
            parts.append(speed)
        if sym.human != "none":
            parts.append(sym.human)
        return " ".join(parts)

    def describe_speed(self, zone: int) -> str:
        """``speed<=0.5``, ``speed=0.5..15``, ``speed>15``; with no speed cut but the stop speed,
        ``stopped`` or nothing (moving)."""
        cuts = self.speed_cuts
        if len(cuts) == 1:
            return "stopped" if zone == 0 else ""
        if zone == 0:
            return f"speed<={cuts[0]:g}"
        if zone == len(cuts):
            return f"speed>{cuts[zone - 1]:g}"
        return f"speed={cuts[zone - 1]:g}..{cuts[zone]:g}"

    @cached_property
    def graph(self) -> nx.MultiDiGraph:
        """The machine as a networkx multigraph: edge key = symbol index, data = symbol/edit."""
        import networkx as nx

        graph = nx.MultiDiGraph(name=self.spec.name, initial=self.initial)
        for info in self.states:
            graph.add_node(info.name, level=info.level, mode=info.mode)
        for src, sym, dst, edit, reason in self.edges:
            graph.add_edge(src, dst, key=sym, symbol=self.alphabet[sym], edit=edit, reason=reason)
        return graph

    @cached_property
    def table(self) -> Table:
        """The flat runtime table; raises :class:`EnforcerError` if the machine is not total
        and deterministic (run the prover to see where)."""
        n_states, n_symbols = len(self.states), len(self.alphabet)
        edits: list[Edit] = [IDENTITY]
        edit_index = {IDENTITY: 0}
        nxt = [[-1] * n_symbols for _ in range(n_states)]
        out = [[0] * n_symbols for _ in range(n_states)]
        why = [[""] * n_symbols for _ in range(n_states)]
        for src, sym, dst, edit, reason in self.edges:
            s = self._index[src]
            if nxt[s][sym] != -1:
                raise EnforcerError(
                    f"non-deterministic: two transitions from {src} on {self.describe_symbol(sym)}"
                )
            nxt[s][sym] = self._index[dst]
            if edit not in edit_index:
                edit_index[edit] = len(edits)
                edits.append(edit)
            out[s][sym] = edit_index[edit]
            why[s][sym] = reason
        for s, row in enumerate(nxt):
            if -1 in row:
                sym = row.index(-1)
                raise EnforcerError(
                    f"not input-complete: no transition from {self.states[s].name} on "
                    f"{self.describe_symbol(sym)}"
                )
        return Table(
            next_state=tuple(map(tuple, nxt)),
            output=tuple(map(tuple, out)),
            edits=tuple(edits),
            reasons=tuple(map(tuple, why)),
        )

    def proof_status(self) -> tuple[bool, str]:
        """(proved, why not): whether :func:`deepguard.proofs.prove` proved *this* automaton (a
        stamp of another automaton, e.g. copied onto a mutant, does not count).

        >>> from deepguard.enforcer import compile_spec
        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> compile_spec(load_spec(shipped_spec_path())).proof_status()
        (False, 'never checked (deepguard.proofs.prove)')
        """
        stamp = self.proof
        if stamp is None:
            return False, "never checked (deepguard.proofs.prove)"
        if stamp.automaton_sha256 != self.sha256():
            return False, "its proof is about another automaton"
        if not stamp.proved:
            return False, f"violates {stamp.violated[0]}: {stamp.message}"
        return True, ""

    # -- identity --------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON form: states, alphabet, zones and every transition with its edit."""
        return self._body(full=True)

    def sha256(self) -> str:
        """Content hash of the machine (states, alphabet, transitions, edits), for certificates.

        The hash of :meth:`to_dict` without ``spec_sha256`` and the transitions' ``reason``
        texts; computed once per automaton (its edges are immutable).
        """
        return self._sha256

    @cached_property
    def _sha256(self) -> str:
        body = self._body(full=False)
        return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()

    def _body(self, full: bool) -> dict[str, Any]:
        """:meth:`to_dict` (``full``) or the hashed form (no ``spec_sha256``, no reasons)."""
        return {
            "spec": self.spec.name,
            **({"spec_sha256": self.spec.sha256()} if full else {}),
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
        }

    def _transitions(self, with_reasons: bool) -> list[dict[str, Any]]:
        """Every edge as JSON; an edit shared by many edges is converted once."""
        edit_bodies: dict[Edit, dict[str, Any]] = {}
        return [
            {
                "from": src,
                "symbol": sym,
                "to": dst,
                "edit": edit_bodies.get(edit) or edit_bodies.setdefault(edit, edit._asdict()),
            }
            | ({"reason": reason} if with_reasons else {})
            for src, sym, dst, edit, reason in self.edges
        ]

    def replace_edges(self, edges: tuple[tuple[str, int, str, Edit, str], ...]) -> Automaton:
        """A copy (of the same class) with other transitions (mutation testing, tools); it is
        not proved (its stamp is dropped)."""
        return replace(self, edges=edges, proof=None, _index={})
