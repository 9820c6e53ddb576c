"""What the prover reads from a spec's ``resume:`` rule (issue 22), from the spec's own
semantics, never from the machine's edges:

* per symbol — *evidence*: a step that may count towards giving the ADS control back (no fault,
  no takeover, no demand for the top level, every decisive signal and every signal the rule
  lists as ``calm`` in band N); *advisory_off*: some advisory signal is above N or faulted;
  *decisive_top*: the requirements decided by the decisive signals at their top band,
  whatever the others (empty: none is);
* per spec — the steps of evidence the rule asks for (``after``), the least it may ask
  (0.5 s of steps at ``timing.fps``) and the cap's restriction in every speed zone.

>>> from pathlib import Path
>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec
>>> a = compile_spec(load_spec(Path("examples/specs/v2-resume.yaml")))
>>> f = resume_facts(a, a.demand)
>>> f.after, f.least_after, f.cap[4].describe(), sum(f.evidence)
(50, 25, 'throttle<=0, brake>=0.2', 30)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from deepguard.enforcer import Automaton, Edit
from deepguard.specs import MIN_BRAKE_DWELL_S
from deepguard.specs.resume import cap_restriction, resume_signals


@dataclass(frozen=True)
class ResumeFacts:
    """The facts of a spec's ``resume`` rule (see the module docstring)."""

    after: int
    least_after: int
    evidence: tuple[bool, ...]
    advisory_off: tuple[bool, ...]
    decisive_top: tuple[frozenset[str], ...]
    cap: tuple[Edit, ...]


def resume_facts(automaton: Automaton, demand: Sequence[int]) -> ResumeFacts | None:
    """The facts of ``automaton``'s resume rule (``demand``: every symbol's demanded level),
    or ``None`` when its spec has none."""
    spec = automaton.spec
    rule = spec.resume
    if rule is None:
        return None
    names = spec.signal_names
    decisive = [k for k, name in enumerate(names) if spec.decided(name)]
    must_be_n = sorted({*decisive, *(names.index(n) for n in resume_signals(spec))})
    advisory = [k for k in range(len(names)) if k not in decisive]
    tops = [len(signal.cuts) for signal in spec.signals.values()]
    top = len(spec.levels)
    evidence: list[bool] = []
    off: list[bool] = []
    at_top: list[frozenset[str]] = []
    for sym, d in zip(automaton.alphabet, demand):
        evidence.append(
            not sym.fault
            and sym.human != "takeover"
            and d < top
            and all(sym.bands[k] == 0 for k in must_be_n)
        )
        off.append(any(sym.faults[k] or sym.bands[k] for k in advisory))
        at_top.append(
            frozenset(
                req
                for k in decisive
                if not sym.faults[k] and sym.bands[k] == tops[k]
                for req in spec.decided(names[k])
            )
        )
    zones = range(len(spec.speed_cuts) + 1)
    return ResumeFacts(
        after=rule.after,
        least_after=math.ceil(MIN_BRAKE_DWELL_S * spec.timing.fps - 1e-9),
        evidence=tuple(evidence),
        advisory_off=tuple(off),
        decisive_top=tuple(at_top),
        cap=tuple(Edit(*cap_restriction(spec.speed_cuts, rule.speed_cap, z)) for z in zones),
    )
