"""The inputs of a guard under test: step inputs, the automaton of a spec, and the hypothesis
strategies that draw them (:mod:`deepguard.testing`).

>>> StepInput({"novelty": "B3"}, Command(0.0, 0.5, 0.0), 8.0).human
'none'
"""

from __future__ import annotations

import math
from bisect import bisect_left, bisect_right
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import hypothesis  # noqa: F401 - the doctests use it
from hypothesis import strategies as st

from deepguard.enforcer import IDENTITY, Automaton, Command, Edit, compile_spec, level_edit
from deepguard.enforcer.runtime import signal_bands
from deepguard.specs import (
    HUMAN_EVENTS,
    SHIPPED_SPECS,
    GuardSpec,
    ResolvedBands,
    Verdict,
    holds,
    load_spec,
    shipped_spec_path,
)

if TYPE_CHECKING:
    from hypothesis.strategies import SearchStrategy

#: How a signal's verdict may be drawn: a band name, a band index, a raw score (signals with
#: resolved cut points only), a :class:`~deepguard.specs.Verdict`.
FORMS = ("band", "index", "score", "verdict")


class StepInput(NamedTuple):
    """One step's inputs; ``enforcer.step(*inputs)`` takes them as they are.

    ``verdicts`` maps every signal to a band name, band index, raw score or
    :class:`~deepguard.specs.Verdict` (a faulted signal: ``Verdict.faulted``, or NaN / ``None``
    when those forms are not drawn); ``speed`` is in m/s, the spec's unit.

    >>> StepInput({"novelty": "B3"}, Command(0.0, 0.5, 0.0), 8.0, "none").speed
    8.0
    """

    verdicts: dict[str, Any]
    command: Command
    speed: float
    human: str = "none"


class Violation(NamedTuple):
    """One violated property at one step of a trace."""

    property: str
    step: int
    message: str


# -- the spec, its symbols and its facts --------------------------------------------------------
_COMPILED: dict[str, Automaton] = {}


def as_automaton(spec: GuardSpec | Automaton | str | Path) -> Automaton:
    """The automaton of a spec: an :class:`~deepguard.enforcer.Automaton` as it is, a
    :class:`~deepguard.specs.GuardSpec` compiled (once per spec), a path loaded, a shipped
    name (``"deepguard"``) found among the shipped specs.

    >>> as_automaton("deepguard").level_names
    ('L1', 'L2', 'L3')
    """
    if isinstance(spec, Automaton):
        return spec
    if isinstance(spec, str | Path):
        path = Path(spec)
        if str(spec) in SHIPPED_SPECS and not path.is_file():
            path = shipped_spec_path(str(spec))
        spec = load_spec(path)
    key = spec.sha256()
    if key not in _COMPILED:
        _COMPILED[key] = compile_spec(spec)
    return _COMPILED[key]


@dataclass(frozen=True)
class GuardView:
    """What the strategies and the judge read from one automaton."""

    automaton: Automaton
    cuts: tuple[tuple[float, ...] | None, ...]
    demand: tuple[int, ...]
    no_heal: tuple[bool, ...]
    edits: dict[tuple[int, int], Edit] = field(repr=False)
    brake: Edit = IDENTITY

    @property
    def spec(self) -> GuardSpec:
        return self.automaton.spec


def guard_view(automaton: Automaton, bands: Any = None) -> GuardView:
    from deepguard.enforcer.compiler import read_bands
    from deepguard.proofs.facts import guard_facts

    spec = automaton.spec
    if getattr(spec, "resume", None) is not None:
        raise ValueError(
            f"spec {spec.name!r} has a resume: rule, which deepguard.testing's runtime "
            "properties do not model yet (they would judge its evidence counting and capped "
            "resumed states wrongly): prove it with `deepguard check`, whose catalogue decides "
            "resume_evidence, resume_capped and resume_restops"
        )
    skip = spec.heal_unless()
    n_speeds = len(spec.speed_cuts) + 1
    return GuardView(
        automaton=automaton,
        cuts=signal_bands(automaton, bands),
        demand=automaton.demand,
        no_heal=tuple(
            skip is not None and holds(skip, read_bands(spec, sym), sym.speed)
            for sym in automaton.alphabet
        ),
        edits={
            (n, z): level_edit(spec, n, z)
            for n in range(1, len(spec.levels) + 1)
            for z in range(n_speeds)
        },
        brake=guard_facts(automaton).brake,
    )


def read_symbol(guard: GuardView, inputs: StepInput) -> int:
    """The alphabet index of a drawn step (its ground truth, read from the drawn values)."""
    a = guard.automaton
    index = 0
    for name, zones, cuts in zip(a.signals, a.signal_zones, guard.cuts):
        value = inputs.verdicts.get(name)
        radix = len(zones) + 1
        if isinstance(value, Verdict):
            band = None if value.fault else value.zone
        elif isinstance(value, str):
            band = zones.index(value)
        elif isinstance(value, int):
            band = value
        elif isinstance(value, float) and math.isfinite(value) and cuts is not None:
            band = bisect_right(cuts, value)
        else:
            band = None
        index = index * radix + (radix - 1 if band is None else band)
    zone = bisect_left(a.speed_cuts, inputs.speed)
    return (index * (len(a.speed_cuts) + 1) + zone) * 3 + HUMAN_EVENTS.index(inputs.human)


def around_cuts(cuts: tuple[float, ...]) -> list[float]:
    """0, half the first cut, every cut with a value just below and just above it, points
    between the cuts and twice the last one, sorted (shrinking goes towards 0)."""
    ends = (*cuts[1:], 2 * cuts[-1])
    points = {0.0, cuts[0] / 2, 2 * cuts[-1]}
    for k, (low, high) in enumerate(zip(cuts, ends)):
        below = low - (cuts[k - 1] if k else 0.0)
        points |= {
            low - min(low * 1e-3, below / 4),
            low,
            low + min(low * 1e-3, (high - low) / 4),
            (low + high) / 2,
        }
    return sorted(points)


# -- strategies ---------------------------------------------------------------------------------
def speeds(spec: GuardSpec | Automaton | str | Path) -> SearchStrategy[float]:
    """Speeds in m/s across the spec's speed zones: 0, every cut and values just below and
    above it, points between the cuts, well above the last one, and any speed up to twice the
    last cut; shrinking towards 0 (stopped).

    >>> hypothesis.find(speeds("deepguard"), lambda v: 0 < v <= 0.5)
    0.25
    """
    cuts = as_automaton(spec).speed_cuts
    return st.one_of(st.sampled_from(around_cuts(cuts)), st.floats(0.0, 2 * cuts[-1]))


def commands() -> SearchStrategy[Command]:
    """ADS commands O (steer in [-1, 1], throttle and brake in [0, 1]), full throttle and no
    brake drawn often; shrinking towards ``(0, 0, 0)``.

    >>> hypothesis.find(commands(), lambda c: c.throttle > 0.9).throttle
    1.0
    """
    unit = st.one_of(st.sampled_from([0.0, 1.0, 0.5]), st.floats(0.0, 1.0))
    return st.builds(Command, st.floats(-1.0, 1.0), unit, unit)


def signal_verdicts(
    spec: GuardSpec | Automaton | str | Path,
    signal: str,
    *,
    bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
    forms: Iterable[str] = FORMS,
    faults: bool = True,
    nominal: bool = False,
) -> SearchStrategy[Any]:
    """One signal's verdicts: its bands in the ``forms`` asked for (raw scores on and just
    below every cut point, where the signal has cut points: ``error`` scale or ``bands``), and
    with ``faults`` a faulted verdict (``Verdict.faulted``; NaN when only scores are drawn,
    ``None`` when neither). Shrinks towards the nominal band; ``nominal`` draws only that band.

    >>> hypothesis.find(signal_verdicts("deepguard", "novelty", forms=["score"]),
    ...                 lambda s: s >= 0.069)
    0.069
    """
    guard = guard_view(as_automaton(spec), bands)
    a = guard.automaton
    k = a.signals.index(signal)
    zones, cuts = a.signal_zones[k], guard.cuts[k]
    forms = [f for f in FORMS if f in set(forms) and (f != "score" or cuts is not None)]
    if not forms:
        raise ValueError(f"no verdict form of {FORMS} applies to signal {signal!r}")
    top = 0 if nominal else len(zones) - 1
    options: list[SearchStrategy[Any]] = []
    if "band" in forms:
        options.append(st.sampled_from(zones[: top + 1]))
    if "index" in forms:
        options.append(st.integers(0, top))
    if "score" in forms:
        assert cuts is not None
        options.append(
            st.sampled_from([x for x in around_cuts(cuts) if not nominal or x < cuts[0]])
        )
    if "verdict" in forms:
        options.append(
            st.integers(0, top).map(
                lambda z: Verdict(zone=z, score=_score(cuts, z), error=_score(cuts, z))
            )
        )
    value = st.one_of(options)
    if not faults:
        return value
    fault = (
        Verdict.faulted("drawn fault")
        if "verdict" in forms
        else (math.nan if "score" in forms else None)
    )
    # about one verdict in eight is a fault; the integer shrinks towards 0 (no fault)
    return st.tuples(st.integers(0, 7), value).map(lambda p: fault if p[0] == 7 else p[1])


def _score(cuts: tuple[float, ...] | None, zone: int) -> float:
    """A representative score of ``zone`` (NaN without cut points)."""
    if cuts is None:
        return math.nan
    return 0.0 if zone == 0 else cuts[zone - 1]


def step_inputs(
    spec: GuardSpec | Automaton | str | Path,
    *,
    bands: Mapping[str, ResolvedBands] | ResolvedBands | None = None,
    forms: Iterable[str] = FORMS,
    faults: bool = True,
    humans: Iterable[str] = HUMAN_EVENTS,
) -> SearchStrategy[StepInput]:
    """One step's inputs: every signal's verdict (:func:`signal_verdicts`), an ADS command
    (:func:`commands`), a speed across the speed zones (:func:`speeds`) and a human event from
    ``humans`` (mostly ``none``).

    >>> step = hypothesis.find(step_inputs("deepguard", forms=["band"]),
    ...                        lambda s: s.verdicts["novelty"] == "B3")
    >>> step.verdicts, step.command, step.speed, step.human
    ({'novelty': 'B3'}, Command(steer=0.0, throttle=0.0, brake=0.0), 0.0, 'none')
    """
    a = as_automaton(spec)
    forms = tuple(forms)
    events = [h for h in HUMAN_EVENTS if h in set(humans)]
    if not events:
        raise ValueError(f"humans must name some of {HUMAN_EVENTS}")
    # "none" six times as often as each other event (and first, so it is what shrinks remain)
    human = st.integers(0, 5 + len(events) - 1).map(lambda i: events[max(0, i - 5)])
    if events[0] != "none":
        human = st.sampled_from(events)
    drawn = st.fixed_dictionaries(
        {
            name: signal_verdicts(a, name, bands=bands, forms=forms, faults=faults)
            for name in a.signals
        }
    )
    calm = st.fixed_dictionaries(
        {
            name: signal_verdicts(a, name, bands=bands, forms=forms, faults=False, nominal=True)
            for name in a.signals
        }
    )
    # one step in four has every signal nominal (calm steps, and nominal prefixes)
    verdicts = st.tuples(st.integers(0, 3), calm, drawn).map(lambda t: t[1] if t[0] == 0 else t[2])
    return st.builds(StepInput, verdicts, commands(), speeds(a), human)


def input_sequences(
    spec: GuardSpec | Automaton | str | Path,
    *,
    max_steps: int | None = None,
    hold: int | None = None,
    **options: Any,
) -> SearchStrategy[list[StepInput]]:
    """Input sequences from a fresh guard: runs of one step's inputs held for 1 to ``hold``
    steps (default ``heal_steps() + 2``, so a held band outlasts self-healing; a human event
    comes on a run's last step, after the situation it reacts to), at most
    ``max_steps`` steps (default ``8 * hold``). They shrink to few short runs, and each run's
    inputs towards nominal ones. ``options`` go to :func:`step_inputs`.

    >>> trace = hypothesis.find(input_sequences("deepguard", forms=["band"]),
    ...                         lambda t: len(t) > 6)
    >>> len(trace), trace[0] == trace[-1]
    (7, True)
    """
    a = as_automaton(spec)
    hold = hold or a.spec.heal_steps() + 2
    limit = max_steps or 8 * hold
    runs = st.lists(st.tuples(step_inputs(a, **options), st.integers(1, hold)), min_size=1)
    return runs.map(lambda rs: [s for step, n in rs for s in _held(step, n)][:limit])


def _held(step: StepInput, n: int) -> list[StepInput]:
    """A run: ``step`` held ``n`` steps, its human event (if any) on the last one."""
    calm = step._replace(human="none")
    return [calm] * (n - 1) + [step]
