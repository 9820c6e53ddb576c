"""Compile a guard spec into its explicit enforcer automaton.

The input alphabet is the product: the value of every signal (one of its bands, or *fault*) ×
the speed zone (zone 0 = stopped) × the human event. For each symbol the compiler computes
the *demanded level*: the highest level whose trigger holds, a faulted signal read as its
``fault_band``, and any fault demanding at least ``fault_level``. States:

* ``NOMINAL`` — no guard active, the ADS command passes unchanged;
* ``<first>.heal1 …`` — self-healing of the first level (when it lists ``self_healing`` and
  ``timing.warning_after > 0``): its trigger is tolerated that many steps without any edit,
  unless the level's ``heal_unless`` holds. The count is kept across calm steps
  (``<first>.heal<k>.c<j>``: *k* tolerated, *j* calm steps since) and forgotten only after the
  first level's ``recover_after`` (at least 0.5 s) consecutive calm steps, so an intermittent
  anomaly is acted on like a lasting one (issue 19);
* ``<level>.r0 … .r(R-1)`` for every level but the top one (``R = recover_after``;
  ``latched: true`` gives one state ``<level>`` left only by a human event or escalation); a
  symbol that demands a higher level escalates at once, one that demands a level ≥ 1 keeps the
  level and resets its counter, a calm symbol counts towards recovery;
* ``<top>`` — the top level (latched: no self-healing back into driving);
* ``DISENGAGED`` (when the top level lists ``safe_disengagement``) — stopped, brake held,
  hand-over requested; left only by a human event;
* ``MANUAL`` — the human drives; the enforcer passes the command through until re-engaged.
* with a ``resume:`` rule (issue 22): ``MANUAL.c1 …`` count the consecutive steps of resume
  evidence in MANUAL (no fault, no takeover, no demand for the top level, the rule's calm
  signals in N); a re-engage on the step that completes ``resume.after`` of them resumes the
  ADS in ``<level>.resumed.r0 …`` (the highest level below the top, its edit joined with the
  rule's speed cap), held until that level's ``recover_after`` all-nominal steps; a re-engage
  no longer leaves DISENGAGED (the human or fallback takes over first).

The output on a transition is the edit of its target state *in the symbol's speed zone* (a
``speed_limit`` brakes above its target and caps throttle at or below it), so a band is reacted
to in the step it is read. ``overrides`` replace single transitions afterwards.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path()))
>>> [s.name for s in automaton.states][:3], len(automaton.states)
(['NOMINAL', 'L1.heal1', 'L1.heal1.c1'], 179)
"""

from __future__ import annotations

from typing import Any

from deepguard.specs import GuardSpec, SpecError, action_restriction, holds
from deepguard.specs.resume import (
    cap_restriction,
    manual_count,
    manual_state,
    resume_recover,
    resume_signals,
    resumed_state,
)

from .automaton import Automaton, StateInfo, Symbol, make_alphabet
from .edits import IDENTITY, Edit


def read_bands(spec: GuardSpec, symbol: Symbol) -> tuple[int, ...]:
    """The band every signal is read as on ``symbol``: a faulted signal as its fault band."""
    return tuple(
        s.fault_zone if f else b
        for b, f, s in zip(symbol.bands, symbol.faults, spec.signals.values())
    )


def demanded_levels(spec: GuardSpec, alphabet: tuple[Symbol, ...]) -> tuple[int, ...]:
    """The level every symbol demands (0 = none): the highest trigger that holds (faulted
    signals read as their fault band), any fault raising it to at least ``fault_level``.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> a = compile_spec(load_spec(shipped_spec_path()))
    >>> demanded_levels(a.spec, a.alphabet)[::6]  # N, B1, B1+, B2, B3, fault (stopped, none)
    (0, 1, 1, 2, 3, 3)
    """
    triggers = spec.triggers()
    floor = spec.fault_level_number
    result = []
    for sym in alphabet:
        bands = read_bands(spec, sym)
        level = max((n for n, c in enumerate(triggers, 1) if holds(c, bands, sym.speed)), default=0)
        result.append(max(level, floor) if sym.fault else level)
    return tuple(result)


def heal_state_names(spec: GuardSpec) -> tuple[str, ...]:
    """The self-healing states of the first level, in order: ``L1.heal1``, its calm steps
    ``L1.heal1.c1`` … (``GuardSpec.heal_forget() - 1`` of them), then ``L1.heal2`` ….

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> names = heal_state_names(load_spec(shipped_spec_path()))
    >>> names[:3], names[25], len(names)
    (('L1.heal1', 'L1.heal1.c1', 'L1.heal1.c2'), 'L1.heal2', 125)
    """
    return tuple(_heal_name(spec.levels[0].name, k, j) for k, j in _heal_counts(spec))


def _heal_counts(spec: GuardSpec) -> list[tuple[int, int]]:
    """(tolerated anomalous steps, calm steps since) of every self-healing state, in order."""
    forget = spec.heal_forget()
    return [(k, j) for k in range(1, spec.heal_steps() + 1) for j in range(forget)]


def _heal_name(first: str, k: int, j: int) -> str:
    return f"{first}.heal{k}" + (f".c{j}" if j else "")


def level_edit(spec: GuardSpec, number: int, speed: int) -> Edit:
    """The edit level ``number`` (1-based) applies in speed zone ``speed``.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> level_edit(load_spec(shipped_spec_path()), 2, 1).describe()
    'throttle<=0.05, warning'
    """
    cap, floor, warning, handover = action_restriction(spec, spec.levels[number - 1].actions, speed)
    return Edit(cap, floor, warning, handover)


class _Builder:
    def __init__(self, spec: GuardSpec) -> None:
        self.spec = spec
        self.top = len(spec.levels)
        self.names = tuple(lv.name for lv in spec.levels)
        self.heal = spec.heal_steps()
        self.heal_unless = spec.heal_unless()
        self.disengages = "safe_disengagement" in spec.levels[-1].actions
        self.recover = {n: spec.recover_bound(n) for n in range(1, self.top)}
        self.forget = spec.heal_forget()
        states = [StateInfo("NOMINAL", 0, "auto")]
        states += [StateInfo(name, 1, "auto") for name in heal_state_names(spec)]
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
        self.resumed: dict[str, int] = {}
        if spec.resume is not None:
            self._resume_states(states)
        self.states = states
        self.heal_states = dict(zip(heal_state_names(spec), _heal_counts(spec)))

    def _resume_states(self, states: list[StateInfo]) -> None:
        """The states of the ``resume`` rule: ``MANUAL.c<j>`` (j consecutive steps of
        evidence, j < ``after``) and the resumed states of the highest level below the top."""
        rule, into = self.spec.resume, self.top - 1
        assert rule is not None
        states += [StateInfo(manual_state(j), 0, "manual") for j in range(1, rule.after)]
        self.resume_bound = resume_recover(self.spec)
        self.resumed = {resumed_state(self.names[into - 1], k): k for k in range(self.resume_bound)}
        states += [StateInfo(name, into, "auto") for name in self.resumed]
        self.calm_signals = [self.spec.signal_names.index(n) for n in resume_signals(self.spec)]

    def resume_evidence(self, sym: Symbol, demand: int) -> bool:
        """A step of the resume evidence: the rule's calm signals in N, no fault, no takeover,
        and no demand for the top level."""
        return (
            not sym.fault
            and sym.human != "takeover"
            and demand < self.top
            and all(sym.bands[i] == 0 for i in self.calm_signals)
        )

    def resume_target(self, state: StateInfo, demand: int, sym: Symbol) -> str | None:
        """The target under the ``resume`` rule, or ``None`` where the rule changes nothing."""
        rule, name = self.spec.resume, state.name
        assert rule is not None
        if state.mode == "disengaged":  # after a stop the human or fallback takes over first
            return name
        if state.mode == "manual":
            if not self.resume_evidence(sym, demand):
                return "MANUAL"
            count = manual_count(name) + 1
            if sym.human == "reengage" and count >= rule.after:
                return next(iter(self.resumed))  # the first resumed state
            return manual_state(min(count, rule.after - 1))
        if name not in self.resumed:
            return None
        k = self.resumed[name]
        if demand >= self.top:
            return self.entry(self.top)
        into = self.names[self.top - 2]
        if demand or sym.fault or any(sym.bands):  # the cap holds until all is nominal
            return resumed_state(into, 0)
        bound = self.resume_bound
        return "NOMINAL" if k + 1 >= bound else resumed_state(into, k + 1)

    def entry(self, n: int) -> str:
        """The state a level is entered in."""
        if n == self.top or self.recover[n] is None:
            return self.names[n - 1]
        return f"{self.names[n - 1]}.r0"

    def skips_healing(self, sym: Symbol) -> bool:
        cond = self.heal_unless
        return cond is not None and holds(cond, read_bands(self.spec, sym), sym.speed)

    def target(self, state: StateInfo, demand: int, sym: Symbol) -> str:
        name = state.name
        if sym.human == "takeover":
            return "MANUAL"
        if self.resumed:
            routed = self.resume_target(state, demand, sym)
            if routed is not None:
                return routed
        if state.mode != "auto":
            return "NOMINAL" if sym.human == "reengage" and demand == 0 else name
        if state.level == self.top:
            return "DISENGAGED" if sym.stopped and self.disengages else name
        healing = name in self.heal_states
        if demand >= 1:
            n = max(demand, state.level)
            if n > 1 or not (healing or name == "NOMINAL") or self.heal == 0:
                return self.entry(n)
            if self.skips_healing(sym):
                return self.entry(1)
            k = self.heal_states[name][0] if healing else 0
            return _heal_name(self.names[0], k + 1, 0) if k < self.heal else self.entry(1)
        if name == "NOMINAL":
            return "NOMINAL"
        if healing:
            k, j = self.heal_states[name]
            if any(sym.faults):  # a fault that demands nothing neither counts nor forgets
                return name
            return "NOMINAL" if j + 1 >= self.forget else _heal_name(self.names[0], k, j + 1)
        bound = self.recover[state.level]
        if bound is None:
            return name
        k = int(name.rsplit(".r", 1)[1]) + 1
        return "NOMINAL" if k >= bound else f"{self.names[state.level - 1]}.r{k}"

    def edit(self, state: StateInfo, speed: int) -> Edit:
        if state.level == 0 or state.name in self.heal_states:
            return IDENTITY
        edit = level_edit(self.spec, state.level, speed)
        if state.name in self.resumed and self.spec.resume is not None:
            cap = cap_restriction(self.spec.speed_cuts, self.spec.resume.speed_cap, speed)
            edit = edit.join(Edit(*cap))
        return edit._replace(handover=edit.handover or state.mode == "disengaged")

    def cause(self, sym: Symbol, demand: int) -> str:
        """``demand L3 (novelty fault -> B3)``: what the symbol demands, and any fault's reading."""
        asked = self.names[demand - 1] if demand else "none"
        faults = [
            f"{name} fault -> {signal.zones[signal.fault_zone]}"
            for (name, signal), faulted in zip(self.spec.signals.items(), sym.faults)
            if faulted
        ]
        return f"demand {asked}" + (f" ({', '.join(faults)})" if faults else "")

    def build(self) -> Automaton:
        spec = self.spec
        n_speeds = len(spec.speed_cuts) + 1
        alphabet = make_alphabet(tuple(len(s.cuts) + 1 for s in spec.signals.values()), n_speeds)
        demand = demanded_levels(spec, alphabet)
        targets = {
            (state.name, index): self.target(state, demand[index], sym)
            for state in self.states
            for index, sym in enumerate(alphabet)
        }
        overridden = _apply_overrides(spec, self, alphabet, targets)
        info = {s.name: s for s in self.states}
        edges = []
        for (src, index), dst in targets.items():
            edit = self.edit(info[dst], alphabet[index].speed)
            why = f"{self.cause(alphabet[index], demand[index])}: {src} -> {dst}: {edit.describe()}"
            if (src, index) in overridden:
                why += f" (override {overridden[src, index]})"
            elif dst in self.resumed and info[src].mode == "manual":
                why += " (resume)"
            edges.append((src, index, dst, edit, why))
        return Automaton(
            spec=spec,
            states=tuple(self.states),
            alphabet=alphabet,
            edges=tuple(edges),
            signals=spec.signal_names,
            signal_zones=tuple(s.zones for s in spec.signals.values()),
            speed_cuts=spec.speed_cuts,
            level_names=self.names,
            demand=demand,
        )


def _resolve(builder: _Builder, name: str, loc: tuple[str | int, ...], entry: bool) -> list[str]:
    """The states an override's ``from`` (``entry=False``) or ``to`` names."""
    names = {s.name for s in builder.states}
    if name in builder.names and name not in names or (name in builder.names and entry):
        n = builder.names.index(name) + 1
        if entry:
            return [builder.entry(n)]
        return [s.name for s in builder.states if s.level == n and s.mode == "auto"]
    if name in names:
        return [name]
    raise SpecError(
        f"no state {name!r} in the compiled automaton (states: {', '.join(sorted(names))})",
        loc=loc,
    )


def _matches(spec: GuardSpec, override: Any, sym: Symbol) -> bool:
    if sym.human != override.human:
        return False
    if override.stopped is not None and sym.stopped != override.stopped:
        return False
    for i, signal in enumerate(spec.signal_names):
        band = override.bands.get(signal)
        if band is None:
            continue
        if band == "fault":
            if not sym.faults[i]:
                return False
        elif sym.faults[i] or spec.signals[signal].zones[sym.bands[i]] != band:
            return False
    return True


def _apply_overrides(
    spec: GuardSpec, builder: _Builder, alphabet: tuple[Symbol, ...], targets: dict
) -> dict[tuple[str, int], int]:
    """Replace the targets the spec's overrides name; returns which override set each one."""
    overridden: dict[tuple[str, int], int] = {}
    for i, override in enumerate(spec.overrides):
        sources = _resolve(builder, override.from_, ("overrides", i, "from"), entry=False)
        (to,) = _resolve(builder, override.to, ("overrides", i, "to"), entry=True)
        for index, sym in enumerate(alphabet):
            if _matches(spec, override, sym):
                for src in sources:
                    targets[src, index] = to
                    overridden[src, index] = i
    return overridden


def compile_spec(spec: GuardSpec) -> Automaton:
    """Compile a validated spec (v1 or v2: both load as the one model) into its
    :class:`Automaton`. Raises :class:`~deepguard.specs.SpecError` when an override names a
    state the machine does not have."""
    return _Builder(spec).build()
