"""Decisions of the properties of resuming the ADS (issue 22): a resume happens only on
evidence, the resumed ADS drives under the cap, and a decisive signal's top band stops it
again at once.

A *resume* is a step from a hand-over state (``MANUAL`` and its counting states, or
``DISENGAGED``) into an automatic state: the ADS gets control back. The *resumed episode*
(for the cap) is the resume step and every later step, without a takeover, on which some
advisory signal is above N or faulted; the *resumed run* (for stopping again) is every state
reachable from a resume without a takeover before NOMINAL is entered again. Without a
``resume:`` rule the three properties hold vacuously (``reengage_safe`` judges a re-engage).

>>> from pathlib import Path
>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec
>>> from .catalogue import CATALOGUE
>>> m = Machine(compile_spec(load_spec(Path("examples/specs/v2-resume.yaml"))))
>>> [DECISIONS[p.id](m, p).holds for p in CATALOGUE if p.id in DECISIONS]
[True, True, True]
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable

from deepguard.enforcer import Edit

from .catalogue import Property
from .machine import Machine, PropertyResult, TraceStep

#: parent links of a search: state -> (previous state, symbol, edit)
Links = dict[str, tuple[str, int, Edit]]


def _hand_over(m: Machine, state: str) -> bool:
    return m.mode[state] != "auto"


def _resumes(m: Machine) -> list[tuple[str, int, str, Edit]]:
    """Every reachable resume step (state, symbol, target, edit), plain symbols first."""
    return [
        (state, sym, dst, edit)
        for state in m.order
        if _hand_over(m, state)
        for sym in m.plain_first
        for dst, edit in m.succ[state][sym]
        if m.mode[dst] == "auto"
    ]


def _trace(
    m: Machine, links: Links, state: str, *more: tuple[int, str, Edit]
) -> tuple[TraceStep, ...]:
    """The trace to ``state`` through ``links`` (back to a state of the machine's shortest-path
    tree), followed by the steps ``more``."""
    chain: list[tuple[int, str, Edit]] = []
    seen = {state}
    while state in links:
        prev, sym, edit = links[state]
        chain.append((sym, state, edit))
        state = prev
        if state in seen:
            break
        seen.add(state)
    return m.trace(state, *chain[::-1], *more)


def _evidence_run(m: Machine, evidence: tuple[bool, ...]) -> tuple[dict[str, int], Links]:
    """For every reachable MANUAL-mode state, the fewest consecutive steps of evidence taken in
    MANUAL that can lead into it (0: entered from elsewhere, or on a step that is no
    evidence), and the links of those shortest runs."""
    least: dict[str, int] = {}
    links: Links = {}
    queue: deque[str] = deque()
    for state in m.order:
        for sym in m.plain_first:
            for dst, edit in m.succ[state][sym]:
                if m.mode[dst] != "manual" or dst in least:
                    continue
                if m.mode[state] != "manual" or not evidence[sym]:
                    least[dst] = 0
                    links[dst] = (state, sym, edit)
                    queue.append(dst)
    while queue:
        state = queue.popleft()
        for sym in m.plain_first:
            if not evidence[sym]:
                continue
            for dst, edit in m.succ[state][sym]:
                if m.mode[dst] == "manual" and dst not in least:
                    least[dst] = least[state] + 1
                    links[dst] = (state, sym, edit)
                    queue.append(dst)
    return least, links


def resume_evidence(m: Machine, prop: Property) -> PropertyResult:
    """A resume happens only on a re-engage that is a step of evidence, after at least
    ``after`` consecutive steps of evidence in MANUAL (itself included), and ``after`` is at
    least 0.5 s of steps."""
    rf = m.facts.resume
    if rf is None:
        return PropertyResult(prop, True, 0)
    if rf.after < rf.least_after:
        return PropertyResult(
            prop,
            False,
            1,
            f"resume.after is {rf.after} step(s), less than the 0.5 s of evidence a resume "
            f"needs ({rf.least_after} steps at {m.spec.timing.fps:g} fps)",
        )
    least, links = _evidence_run(m, rf.evidence)
    cases = 0
    for state, sym, dst, edit in _resumes(m):
        cases += 1
        count = least[state] + 1 if m.mode[state] == "manual" else 0
        human = m.alphabet[sym].human
        if human == "reengage" and rf.evidence[sym] and count >= rf.after:
            continue
        if human != "reengage":
            why = "without a re-engage event"
        elif not rf.evidence[sym]:
            why = (
                "on a step that is no evidence (a decisive or calm signal above N, a fault, or "
                "a demand for the top level)"
            )
        else:
            why = f"after only {count} consecutive step(s) of evidence (resume.after: {rf.after})"
        return PropertyResult(
            prop,
            False,
            cases,
            f"{state} gives the ADS control back in {dst} on {m.symbol(sym)} {why}",
            _trace(m, links, state, (sym, dst, edit)),
        )
    return PropertyResult(prop, True, cases)


def _episode(
    m: Machine, keep: Callable[[int], bool], stop_at_nominal: bool
) -> tuple[list[tuple[str, int, str, Edit]], Links]:
    """The steps of the resumed episodes: every resume step, then every step without a
    takeover on a symbol ``keep`` accepts from a state entered on one (not beyond NOMINAL when
    ``stop_at_nominal``), breadth first; and the links back to the resumes."""
    links: Links = {}
    steps = _resumes(m)
    queue: deque[str] = deque()
    for state, sym, dst, edit in steps:
        if dst not in links:
            links[dst] = (state, sym, edit)
            queue.append(dst)
    inside = set(links)
    while queue:
        state = queue.popleft()
        if stop_at_nominal and state == m.initial:
            continue
        for sym in m.plain_first:
            if m.alphabet[sym].human == "takeover" or not keep(sym):
                continue
            for dst, edit in m.succ[state][sym]:
                steps.append((state, sym, dst, edit))
                if dst not in inside and m.mode[dst] != "manual":
                    inside.add(dst)
                    links[dst] = (state, sym, edit)
                    queue.append(dst)
    return steps, links


def resume_capped(m: Machine, prop: Property) -> PropertyResult:
    """Every resume step, and every later step while some advisory signal is above N or
    faulted (no takeover), outputs at least the cap in its speed zone: throttle 0 and the cap's
    brake above its target, the hold throttle at or below it."""
    rf = m.facts.resume
    if rf is None:
        return PropertyResult(prop, True, 0)
    steps, links = _episode(m, lambda sym: rf.advisory_off[sym], stop_at_nominal=False)
    for cases, (state, sym, dst, edit) in enumerate(steps, 1):
        cap = rf.cap[m.alphabet[sym].speed]
        if edit.covers(cap):
            continue
        when = "resumes" if _hand_over(m, state) else "drives resumed"
        return PropertyResult(
            prop,
            False,
            cases,
            f"{state} {when} on {m.symbol(sym)} with '{edit.describe()}', short of the "
            f"resume cap '{cap.describe()}'",
            _trace(m, links, state, (sym, dst, edit)),
        )
    return PropertyResult(prop, True, len(steps))


def resume_restops(m: Machine, prop: Property) -> PropertyResult:
    """After a resume, until NOMINAL is entered again (no takeover), a decisive signal at its
    top band, whatever the others, is answered that very step by a brake step into a level
    that protects every requirement the signal decides."""
    rf = m.facts.resume
    if rf is None:
        return PropertyResult(prop, True, 0)
    brake, protects = m.facts.brake, m.facts.protects
    steps, links = _episode(m, lambda sym: True, stop_at_nominal=True)
    cases = 0
    for state, sym, dst, edit in steps:
        decided = rf.decisive_top[sym]
        if not decided or _hand_over(m, state) or state == m.initial:
            continue
        cases += 1
        missing = sorted(decided - protects[m.level[dst]])
        if edit.covers(brake) and not missing:
            continue
        why = (
            f"with '{edit.describe()}' instead of a brake step (throttle 0, brake >= "
            f"{brake.min_brake:g})"
            if not edit.covers(brake)
            else f"whose level does not protect {', '.join(missing)}"
        )
        return PropertyResult(
            prop,
            False,
            cases,
            f"{m.symbol(sym)} (a decisive signal at its top band) in the resumed {state} "
            f"leads to {dst} (level {m.level[dst]}) {why}",
            _trace(m, links, state, (sym, dst, edit)),
        )
    return PropertyResult(prop, True, cases)


DECISIONS: dict[str, Callable[[Machine, Property], PropertyResult]] = {
    "resume_evidence": resume_evidence,
    "resume_capped": resume_capped,
    "resume_restops": resume_restops,
}
