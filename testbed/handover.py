"""The human's side of a hand-over in the closed loop: when they take over, when they give back.

The enforcer requests a hand-over (``Decision.handover``) and waits, brake held, for the
driver event ``"takeover"``; under manual control it waits for ``"reengage"``. The testbed's
human answers with :class:`HandoverProtocol`, stepped once per guarded step on the enforcer's
decision; the event it returns goes with the enforcer's next step.

A guard whose spec has a ``resume:`` rule gives control back on evidence, not at an
all-nominal step (docs/spec-language.md, "Resuming the ADS"): the human (or the fallback that
drives the car back to the centre) offers the re-engage, once it has driven ``reengage_after``
steps, at every step where the guard's state says the rule's evidence is one step short
(:func:`resume_ready`), and the guard accepts it when that step is evidence too.
"""

from __future__ import annotations

from typing import Any, Literal

from deepguard.specs.resume import MANUAL_STATE, manual_count

#: A driver event for :meth:`deepguard.enforcer.Enforcer.step` (its ``human`` argument).
HumanEvent = Literal["none", "takeover", "reengage"]


class HandoverProtocol:
    """Takes over ``human_delay`` steps after a hand-over request; gives control back to the
    ADS after ``reengage_after`` manual steps, at the first nominal verdict.

    The reaction delay counts from the first step of a request (a request that lapses without
    a takeover keeps its start until the human has driven); the manual steps count afresh
    after each re-engagement. ``requests`` counts the hand-over requests answered or pending.

    >>> protocol = HandoverProtocol(human_delay=2, reengage_after=3)
    >>> [protocol.update("disengaged", handover=True, nominal=False) for _ in range(3)]
    ['none', 'none', 'takeover']
    >>> [protocol.update("manual", handover=False, nominal=True) for _ in range(3)]
    ['none', 'none', 'reengage']
    >>> protocol.requests
    1

    Under a ``resume:`` rule (``ready`` not ``None``) the human offers the re-engage at every
    step the guard is ready for it, whatever the other signals say, until the ADS drives:

    >>> protocol = HandoverProtocol(human_delay=0, reengage_after=2)
    >>> [protocol.update("manual", False, nominal=False, ready=r) for r in (True, False, True)]
    ['none', 'none', 'reengage']
    >>> protocol.update("manual", False, nominal=False, ready=True)  # refused: offered again
    'reengage'
    """

    def __init__(self, human_delay: int, reengage_after: int) -> None:
        self.human_delay = int(human_delay)
        self.reengage_after = int(reengage_after)
        self.reset()

    def reset(self) -> None:
        """Start of a run: no request pending, no manual step driven, nothing counted."""
        self.requests = 0
        self.manual_steps = 0
        self.waited: int | None = None  # steps since the pending request began

    def update(
        self, mode: str, handover: bool, nominal: bool, ready: bool | None = None
    ) -> HumanEvent:
        """The human's event after a decision in ``mode`` (``auto``/``disengaged``/``manual``)
        with hand-over flag ``handover``, the monitor's verdict being ``nominal`` or not;
        ``ready``: under a ``resume:`` rule, whether the guard would accept a re-engage on a
        step of evidence now (:func:`resume_ready`; ``None``: no such rule)."""
        if mode == "manual":
            self.manual_steps += 1
            self.waited = None
            if ready is not None:  # a resume rule: offer while the guard is ready for it
                return "reengage" if self.manual_steps >= self.reengage_after and ready else "none"
            if self.manual_steps >= self.reengage_after and nominal:
                self.manual_steps = 0
                return "reengage"
            return "none"
        if ready is not None:  # the ADS drives again: the next stint counts afresh
            self.manual_steps = 0
        if self.waited is not None:
            self.waited += 1
        if handover:
            if self.waited is None:
                self.waited = 0
                self.requests += 1
            if self.waited >= self.human_delay:
                return "takeover"
        return "none"


def resume_ready(state: str, automaton: Any) -> bool | None:
    """Under ``automaton``'s ``resume:`` rule, whether its manual ``state`` holds all the
    evidence but the step a re-engage goes with (``None``: the spec has no rule).

    >>> from pathlib import Path
    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> resume = compile_spec(load_spec(Path("examples/specs/v2-resume.yaml")))  # after: 50
    >>> resume_ready("MANUAL.c48", resume), resume_ready("MANUAL.c49", resume)
    (False, True)
    >>> resume_ready("MANUAL", compile_spec(load_spec(shipped_spec_path()))) is None
    True
    """
    rule = getattr(automaton.spec, "resume", None)
    if rule is None:
        return None
    if state != MANUAL_STATE and not state.startswith(MANUAL_STATE + ".c"):
        return False
    return manual_count(state) + 1 >= rule.after
