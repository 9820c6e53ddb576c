"""The human's side of a hand-over in the closed loop: when they take over, when they give back.

The enforcer requests a hand-over (``Decision.handover``) and waits, brake held, for the
driver event ``"takeover"``; under manual control it waits for ``"reengage"``. The testbed's
human answers with :class:`HandoverProtocol`, stepped once per guarded step on the enforcer's
decision; the event it returns goes with the enforcer's next step.
"""

from __future__ import annotations

from typing import Literal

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

    def update(self, mode: str, handover: bool, nominal: bool) -> HumanEvent:
        """The human's event after a decision in ``mode`` (``auto``/``disengaged``/``manual``)
        with hand-over flag ``handover``, the monitor's verdict being ``nominal`` or not."""
        if mode == "manual":
            self.manual_steps += 1
            self.waited = None
            if self.manual_steps >= self.reengage_after and nominal:
                self.manual_steps = 0
                return "reengage"
            return "none"
        if self.waited is not None:
            self.waited += 1
        if handover:
            if self.waited is None:
                self.waited = 0
                self.requests += 1
            if self.waited >= self.human_delay:
                return "takeover"
        return "none"
