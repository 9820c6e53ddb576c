"""What a v2 spec asks of its guard, read by the independent oracle from the spec itself.

The oracle (:mod:`deepguard.proofs.oracle`) judges a transition table against a
:class:`SpecReading`: per input symbol the level the spec's triggers demand, whether the symbol
is nominal, anomalous or dangerous, whether it forbids self-healing and the speed zone its edit
depends on; per level what its actions ask of a command; and the timing. All of it is read from
the pydantic model's fields by this module's own code: the trigger conditions as written are
parsed and evaluated here (not by ``deepguard.specs.holds``), and nothing comes from the
checker's facts (:mod:`deepguard.proofs.facts`) or from the compiler.

>>> from pathlib import Path
>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec
>>> automaton = compile_spec(load_spec(Path("examples/specs/v2-speed-dependent.yaml")))
>>> reading = read_guard_spec(automaton)
>>> reading.top_level, reading.recovery_bounds, reading.heal_bound, reading.brake_floor
(3, {1: 25, 2: 25}, 5, 0.8)
>>> len(reading.healing_states), reading.heal_forget, reading.demanded_level[0]
(125, 25, 0)
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

from deepguard.enforcer import Automaton
from deepguard.specs import GuardSpec

from .oracle_spec import (
    ADVISORY,
    LevelAsks,
    dwell_steps,
    emergency_floor,
    level_asks,
    zone_speed,
)

#: the band every signal starts in (below its first cut point)
NOMINAL_BAND = "N"
#: ``fault_level: NOMINAL``: a fault adds no level floor (the triggers alone decide)
NO_FAULT_FLOOR = "NOMINAL"
SELF_HEALING = "self_healing"
SAFE_DISENGAGEMENT = "safe_disengagement"
NO_HUMAN_EVENT = "none"
#: one condition atom: ``SIGNAL >= BAND``, ``SIGNAL < BAND``, ``speed > X``, ``speed <= X``
_ATOM = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_-]*)\s*(>=|<=|>|<)\s*([A-Za-z0-9_.+-]+)\s*$")


@dataclass(frozen=True)
class SpecReading:
    """What the spec asks for, per input symbol (tuples indexed like the alphabet) and per
    level (numbered from 1, least restrictive first; ``protects[0]``, no level, protects
    nothing). ``decided_alone``: the requirements a decisive signal alone at its top band
    decides on that symbol (none on any other symbol); ``heal_forget``: the calm steps after
    which a self-healing episode is forgotten."""

    demanded_level: tuple[int, ...]
    nominal: tuple[bool, ...]
    anomalous: tuple[bool, ...]
    top_demanded: tuple[bool, ...]
    dangerous: tuple[bool, ...]
    heal_forbidden: tuple[bool, ...]
    speed_context: tuple[int, ...]
    band_raises: tuple[tuple[int, int], ...]
    speed_raises: tuple[tuple[int, int], ...]
    decided_alone: tuple[frozenset[str], ...]
    level_actions: tuple[tuple[str, ...], ...]
    protects: tuple[frozenset[str], ...]
    asks: LevelAsks
    brake_floor: float
    heal_bound: int
    heal_forget: int
    recovery_bounds: dict[int, int]
    disengages: bool
    healing_states: frozenset[str]

    @property
    def top_level(self) -> int:
        """Number of the top level."""
        return len(self.level_actions)


# -- fault bands, fault floor, self-healing exceptions --------------------------------------------
def fault_band_index(signal: Any) -> int:
    """The band a faulted signal is read as (default: its top band).

    >>> from deepguard.specs import Signal
    >>> fault_band_index(Signal(cuts={"B1": 0.05, "B2": 0.06}))
    2
    """
    band = signal.fault_band
    bands = (NOMINAL_BAND, *signal.cuts)
    return len(bands) - 1 if band is None else bands.index(band)


def fault_floor(spec: Any) -> int:
    """The level a fault demands at least: ``fault_level``'s number, the top level when it is
    unset, 0 for ``NOMINAL`` (no floor).

    >>> from types import SimpleNamespace as Model
    >>> levels = (Model(name="warn"), Model(name="stop"))
    >>> [fault_floor(Model(levels=levels, fault_level=f)) for f in (None, "warn", "NOMINAL")]
    [2, 1, 0]
    """
    named = spec.fault_level
    names = [level.name for level in spec.levels]
    if named is None:
        return len(names)
    return 0 if named == NO_FAULT_FLOOR else names.index(named) + 1


def heal_unless(level: Any) -> Any:
    """The condition under which the first level skips self-healing (``None``: never).

    >>> from types import SimpleNamespace as Model
    >>> heal_unless(Model(heal_unless=None)), heal_unless(Model(heal_unless="x >= B2"))
    (None, 'x >= B2')
    """
    return level.heal_unless


# -- conditions ----------------------------------------------------------------------------------
class SymbolView(NamedTuple):
    """One symbol as a condition sees it: each signal's band index (a faulted signal already
    read as its fault band) and a speed (m/s) inside the symbol's speed zone."""

    bands: Mapping[str, int]
    speed: float


Predicate = Callable[[SymbolView], bool]


def parse_condition(condition: Any, bands_of: Mapping[str, Sequence[str]]) -> Predicate:
    """A condition as written (an atom, or ``all`` / ``any`` of conditions, as model objects or
    plain mappings) as a predicate; ``bands_of`` names every signal's bands, lowest first.

    >>> holds = parse_condition({"any": ["x >= B2", {"all": ["x < B2", "speed > 15"]}]},
    ...                         {"x": ("N", "B1", "B2")})
    >>> holds(SymbolView({"x": 2}, 3.0)), holds(SymbolView({"x": 0}, 20.0))
    (True, True)
    >>> holds(SymbolView({"x": 1}, 15.0))
    False
    """
    if isinstance(condition, str):
        return _parse_atom(condition, bands_of)
    fields = condition if isinstance(condition, Mapping) else dict(condition)
    compound = [(k, v) for k, v in fields.items() if k in ("all", "any") and v is not None]
    if len(compound) != 1:
        raise ValueError(f"the oracle cannot read the condition {condition!r}")
    ((combinator, parts),) = compound
    branches = tuple(parse_condition(part, bands_of) for part in parts)
    if combinator == "all":
        return lambda view: all(branch(view) for branch in branches)
    return lambda view: any(branch(view) for branch in branches)


def _parse_atom(text: str, bands_of: Mapping[str, Sequence[str]]) -> Predicate:
    """One atom: a signal compared to one of its bands, or the speed to a number."""
    match = _ATOM.match(text)
    if match is None:
        raise ValueError(f"the oracle cannot read the condition {text!r}")
    left, op, right = match.groups()
    if left == "speed" and op in (">", "<="):
        limit = float(right)
        if op == ">":
            return lambda view: view.speed > limit
        return lambda view: view.speed <= limit
    if left in bands_of and op in (">=", "<"):
        band = list(bands_of[left]).index(right)
        if op == ">=":
            return lambda view: view.bands[left] >= band
        return lambda view: view.bands[left] < band
    raise ValueError(f"the oracle cannot read the condition {text!r}")


# -- the reading -------------------------------------------------------------------------------
def read_guard_spec(automaton: Automaton) -> SpecReading:
    """Read a v2 automaton's spec (and the symbols of its alphabet) into a :class:`SpecReading`.

    >>> from pathlib import Path
    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec
    >>> automaton = compile_spec(load_spec(Path("examples/specs/v2-two-signals.yaml")))
    >>> reading = read_guard_spec(automaton)
    >>> automaton.describe_symbol(149), reading.demanded_level[149], reading.dangerous[149]
    ('novelty=fault uncertainty=fault reengage', 4, True)
    """
    spec: GuardSpec = automaton.spec  # type: ignore[assignment]
    alphabet, levels, top = automaton.alphabet, spec.levels, len(spec.levels)
    bands_of = {name: (NOMINAL_BAND, *s.cuts) for name, s in spec.signals.items()}
    views = [_view(spec, symbol) for symbol in alphabet]
    demanded = _demanded_levels(spec, bands_of, alphabet, views)
    unless = heal_unless(levels[0])
    no_heal = parse_condition(unless, bands_of) if unless is not None else None
    asks = level_asks(spec)
    return SpecReading(
        demanded_level=demanded,
        nominal=tuple(
            not any(s.faults) and not any(s.bands) and s.human == NO_HUMAN_EVENT for s in alphabet
        ),
        anomalous=tuple(d > 0 for d in demanded),
        top_demanded=tuple(d == top for d in demanded),
        dangerous=tuple(d == top or any(s.faults) for d, s in zip(demanded, alphabet)),
        heal_forbidden=tuple(no_heal is not None and no_heal(view) for view in views),
        speed_context=tuple(s.speed for s in alphabet),
        band_raises=_band_raises(alphabet, [len(b) for b in bands_of.values()]),
        speed_raises=_speed_raises(alphabet, len(spec.speed_cuts) + 1),
        decided_alone=tuple(decided_alone(spec, symbol) for symbol in alphabet),
        level_actions=tuple(level.actions for level in levels),
        protects=(frozenset(), *(frozenset(level.protects) for level in levels)),
        asks=asks,
        brake_floor=emergency_floor(spec, asks),
        heal_bound=spec.timing.warning_after if healing_counts(spec) else 0,
        heal_forget=heal_forget_window(spec),
        recovery_bounds={
            n: level.recover_after or spec.timing.recover_after
            for n, level in enumerate(levels[:-1], 1)
            if not level.latched
        },
        disengages=SAFE_DISENGAGEMENT in levels[-1].actions,
        healing_states=healing_state_names(spec),
    )


def decided_alone(spec: GuardSpec, symbol: Any) -> frozenset[str]:
    """The requirements decided by the one signal raised on ``symbol`` when it is decisive and
    at its top band, every other signal N, no fault, no human event (else: none).

    A decisive signal (the default role) decides its ``decides`` (default: every requirement);
    an advisory one decides nothing.
    """
    raised = [k for k, band in enumerate(symbol.bands) if band > 0]
    if any(symbol.faults) or symbol.human != NO_HUMAN_EVENT or len(raised) != 1:
        return frozenset()
    signal = list(spec.signals.values())[raised[0]]
    if symbol.bands[raised[0]] != len(signal.cuts) or signal.role == ADVISORY:
        return frozenset()
    return frozenset(spec.requirements if signal.decides is None else signal.decides)


def heal_forget_window(spec: GuardSpec) -> int:
    """Consecutive calm steps after which a self-healing episode is forgotten: the first level's
    ``recover_after`` (default ``timing.recover_after``, also when it is latched), but at least
    the steps of the dwell floor (0.5 s at ``timing.fps``).

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> heal_forget_window(load_spec(shipped_spec_path()))
    25
    """
    first, default = spec.levels[0], spec.timing.recover_after
    own = default if first.latched or len(spec.levels) < 2 else first.recover_after or default
    return max(own, dwell_steps(spec.timing.fps))


def healing_counts(spec: GuardSpec) -> list[tuple[int, int]]:
    """(tolerated anomalous steps k, calm steps since j) of every self-healing state the first
    level declares: k = 1 .. ``warning_after``, j = 0 .. forget window - 1, when it lists
    ``self_healing`` and a higher level exists (else none)."""
    first = spec.levels[0]
    if SELF_HEALING not in first.actions or len(spec.levels) < 2:
        return []
    window = heal_forget_window(spec)
    return [(k, j) for k in range(1, spec.timing.warning_after + 1) for j in range(window)]


def healing_state_names(spec: GuardSpec) -> frozenset[str]:
    """The self-healing states the spec's first level declares: ``<first>.heal<k>`` and
    ``<first>.heal<k>.c<j>`` for every count of :func:`healing_counts`.

    >>> from pathlib import Path
    >>> from deepguard.specs import load_spec
    >>> names = healing_state_names(load_spec(Path("examples/specs/v2-speed-dependent.yaml")))
    >>> sorted(names)[:2], "warn.heal5.c24" in names
    (['warn.heal1', 'warn.heal1.c1'], True)
    """
    first = spec.levels[0].name
    return frozenset(f"{first}.heal{k}" + (f".c{j}" if j else "") for k, j in healing_counts(spec))


def _demanded_levels(
    spec: GuardSpec,
    bands_of: Mapping[str, Sequence[str]],
    alphabet: Sequence[Any],
    views: Sequence[SymbolView],
) -> tuple[int, ...]:
    """Per symbol: the highest level whose trigger holds, at least the fault floor on a fault."""
    triggers = [parse_condition(level.trigger, bands_of) for level in spec.levels]
    floor = fault_floor(spec)
    demanded = []
    for symbol, view in zip(alphabet, views):
        level = max((n for n, holds in enumerate(triggers, 1) if holds(view)), default=0)
        demanded.append(max(level, floor) if any(symbol.faults) else level)
    return tuple(demanded)


def _view(spec: GuardSpec, symbol: Any) -> SymbolView:
    """The symbol as conditions see it (faulted signals read as their fault band)."""
    bands = {
        name: fault_band_index(signal) if faulted else band
        for (name, signal), band, faulted in zip(spec.signals.items(), symbol.bands, symbol.faults)
    }
    return SymbolView(bands, zone_speed(spec.speed_cuts, symbol.speed))


def _speed_raises(alphabet: Sequence[Any], zones: int) -> tuple[tuple[int, int], ...]:
    """(lower, higher) symbol pairs where the speed is in a higher zone, all else equal."""
    index = {symbol: i for i, symbol in enumerate(alphabet)}
    return tuple(
        (i, index[symbol._replace(speed=higher)])
        for i, symbol in enumerate(alphabet)
        for higher in range(symbol.speed + 1, zones)
    )


def _band_raises(
    alphabet: Sequence[Any], band_counts: Sequence[int]
) -> tuple[tuple[int, int], ...]:
    """(lower, higher) symbol pairs where one unfaulted signal is in a higher band, all else
    equal."""
    index = {symbol: i for i, symbol in enumerate(alphabet)}
    pairs = []
    for i, symbol in enumerate(alphabet):
        for k, count in enumerate(band_counts):
            if symbol.faults[k]:
                continue
            for higher in range(symbol.bands[k] + 1, count):
                bands = (*symbol.bands[:k], higher, *symbol.bands[k + 1 :])
                pairs.append((i, index[symbol._replace(bands=bands)]))
    return tuple(pairs)
