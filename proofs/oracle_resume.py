"""The oracle's judges of the properties of resuming the ADS (issue 22).

They read the spec's ``resume:`` rule with their own code (the signals' roles, the rule's
``calm`` signals and cap, the demanded levels of the oracle's reading) and drive the table
forward from NOMINAL: ``resume_evidence`` on pairs (state, consecutive steps of evidence taken
in MANUAL), ``resume_capped`` on the steps of the resumed episodes (the cap judged by what an
edit does to the probe commands at a speed inside the zone), ``resume_restops`` on the states
reachable after a resume before NOMINAL. A *resume* is a step from a MANUAL or DISENGAGED
state into an automatic one.

>>> from pathlib import Path
>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec
>>> from .oracle import Oracle
>>> automaton = compile_spec(load_spec(Path("examples/specs/v2-resume.yaml")))
>>> table = automaton.table
>>> edits = [[table.edits[o] for o in row] for row in table.output]
>>> judges = ResumeJudges(Oracle(automaton), table.next_state, edits)
>>> judges.resume_evidence_violated(), judges.resume_capped_violated()
(False, False)
>>> judges.resume_restops_violated()
False
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

from .oracle_spec import ADVISORY, PROBES, Asked, dwell_steps, zone_speed
from .oracle_table import AUTO, MANUAL, REENGAGE, TAKEOVER, TableBase, fits


@dataclass(frozen=True)
class ResumeReading:
    """The oracle's reading of a ``resume:`` rule: per symbol evidence, an advisory signal
    off N (or faulted) and the requirements decided by the decisive signals at their top band;
    per speed zone what the cap asks of every probe; the steps of evidence asked and the least
    allowed."""

    after: int
    least_after: int
    evidence: tuple[bool, ...]
    advisory_off: tuple[bool, ...]
    decisive_top: tuple[frozenset[str], ...]
    cap_asks: tuple[tuple[Asked, ...], ...]


def read_resume(spec: object, alphabet: object, demanded: tuple[int, ...]) -> ResumeReading | None:
    """The rule of ``spec`` read for ``alphabet`` (``None``: the spec has no ``resume:``)."""
    rule = getattr(spec, "resume", None)
    if rule is None:
        return None
    signals = list(spec.signals.items())  # type: ignore[attr-defined]
    top = len(spec.levels)  # type: ignore[attr-defined]
    decisive = [k for k, (_, s) in enumerate(signals) if s.role != ADVISORY]
    requirements = tuple(spec.requirements)  # type: ignore[attr-defined]
    calm = set(rule.calm or ())
    watched = [k for k, (name, s) in enumerate(signals) if s.role != ADVISORY or name in calm]
    evidence: list[bool] = []
    off: list[bool] = []
    at_top: list[frozenset[str]] = []
    for symbol, level in zip(alphabet, demanded):  # type: ignore[call-overload]
        bands, faults = symbol.bands, symbol.faults
        evidence.append(
            not any(faults)
            and symbol.human != TAKEOVER
            and level < top
            and all(bands[k] == 0 for k in watched)
        )
        off.append(any(faults[k] or bands[k] > 0 for k in range(len(signals)) if k not in decisive))
        at_top.append(
            frozenset(
                req
                for k in decisive
                if not faults[k] and bands[k] == len(signals[k][1].cuts)
                for req in (signals[k][1].decides or requirements)
            )
        )
    cap, cuts = rule.speed_cap, spec.speed_cuts  # type: ignore[attr-defined]
    asks = []
    for zone in range(len(cuts) + 1):
        above = zone_speed(cuts, zone) > cap.target
        asks.append(
            tuple(
                Asked(0.0, max(p.brake, cap.brake), False, False)
                if above
                else Asked(min(p.throttle, cap.hold_throttle), p.brake, False, False)
                for p in PROBES
            )
        )
    return ResumeReading(
        after=rule.after,
        least_after=dwell_steps(spec.timing.fps),  # type: ignore[attr-defined]
        evidence=tuple(evidence),
        advisory_off=tuple(off),
        decisive_top=tuple(at_top),
        cap_asks=tuple(asks),
    )


class ResumeJudges(TableBase):
    """The judges of ``resume_evidence``, ``resume_capped`` and ``resume_restops``."""

    @cached_property
    def resume(self) -> ResumeReading | None:
        """The spec's rule as this oracle reads it."""
        o = self.oracle
        return read_resume(o.automaton.spec, o.alphabet, self.reading.demanded_level)

    def _resume_steps(self) -> list[tuple[int, int, int]]:
        """(state, symbol, target) of every reachable step from a MANUAL or DISENGAGED state
        into an automatic one."""
        mode_of = self.oracle.mode_of
        return [
            (state, symbol, target)
            for state in self.reachable
            if mode_of[state] != AUTO
            for symbol in self.oracle.symbols
            if mode_of[target := self.next_state[state][symbol]] == AUTO
        ]

    def resume_evidence_violated(self) -> bool:
        rule = self.resume
        if rule is None:
            return False
        if rule.after < rule.least_after:
            return True
        mode_of, alphabet = self.oracle.mode_of, self.oracle.alphabet
        start = (self.oracle.initial, 0)
        seen, stack = {start}, [start]
        while stack:
            state, count = stack.pop()
            row = self.next_state[state]
            for symbol in self.oracle.symbols:
                target = row[symbol]
                counts = mode_of[state] == MANUAL and rule.evidence[symbol]
                now = min(count + 1, rule.after) if counts else 0
                if mode_of[state] != AUTO and mode_of[target] == AUTO:
                    if alphabet[symbol].human != REENGAGE or not rule.evidence[symbol]:
                        return True
                    if now < rule.after:
                        return True
                pair = (target, now if mode_of[target] == MANUAL else 0)
                if pair not in seen:
                    seen.add(pair)
                    stack.append(pair)
        return False

    def resume_capped_violated(self) -> bool:
        rule = self.resume
        if rule is None:
            return False
        speed = [s.speed for s in self.oracle.alphabet]
        stack: list[int] = []
        for state, symbol, target in self._resume_steps():
            if not fits(self.edits[state][symbol], rule.cap_asks[speed[symbol]]):
                return True
            stack.append(target)
        seen = set(stack)
        going_on = [a for a in self.oracle.no_takeover_symbols if rule.advisory_off[a]]
        while stack:
            state = stack.pop()
            for symbol in going_on:
                if not fits(self.edits[state][symbol], rule.cap_asks[speed[symbol]]):
                    return True
                target = self.next_state[state][symbol]
                if target not in seen and self.oracle.mode_of[target] != MANUAL:
                    seen.add(target)
                    stack.append(target)
        return False

    def resume_restops_violated(self) -> bool:
        rule = self.resume
        if rule is None:
            return False
        oracle = self.oracle
        protects = self.reading.protects
        stack = [target for _, _, target in self._resume_steps()]
        seen = set(stack)
        at_top = [a for a in oracle.no_takeover_symbols if rule.decisive_top[a]]
        while stack:
            state = stack.pop()
            if state == oracle.initial:
                continue
            row, edits = self.next_state[state], self.edits[state]
            if oracle.mode_of[state] == AUTO:
                for symbol in at_top:
                    covered = rule.decisive_top[symbol] <= protects[oracle.level_of[row[symbol]]]
                    if not self.brakes(edits[symbol]) or not covered:
                        return True
            for symbol in oracle.no_takeover_symbols:
                target = row[symbol]
                if target not in seen and oracle.mode_of[target] != MANUAL:
                    seen.add(target)
                    stack.append(target)
        return False
