"""The human's hand-over protocol: reaction delay, manual stint, re-engagement at nominal."""

from __future__ import annotations

from hypothesis import given
from hypothesis import strategies as st

from deepguard.testbed.handover import HandoverProtocol

MODES = ("auto", "disengaged", "manual")
decisions = st.lists(st.tuples(st.sampled_from(MODES), st.booleans(), st.booleans()), max_size=80)


def _inline(delay: int, after: int, seq: list[tuple[str, bool, bool]]) -> tuple[list[str], int]:
    """The loop's former inline hand-over code (indexed by step), as the reference."""
    events, handover_at, manual, requests = [], None, 0, 0
    for step, (mode, handover, nominal) in enumerate(seq):
        event = "none"
        if mode == "manual":
            manual += 1
            handover_at = None
            if manual >= after and nominal:
                event, manual = "reengage", 0
        elif handover:
            if handover_at is None:
                handover_at, requests = step, requests + 1
            if step - handover_at >= delay:
                event = "takeover"
        events.append(event)
    return events, requests


@given(delay=st.integers(0, 6), after=st.integers(1, 6), seq=decisions)
def test_answers_as_the_loop_did(delay: int, after: int, seq: list) -> None:
    protocol = HandoverProtocol(delay, after)
    events = [protocol.update(*d) for d in seq]
    assert (events, protocol.requests) == _inline(delay, after, seq)


@given(delay=st.integers(0, 30), waiting=st.integers(0, 60))
def test_the_human_takes_over_exactly_after_the_reaction_delay(delay: int, waiting: int) -> None:
    protocol = HandoverProtocol(human_delay=delay, reengage_after=10)
    events = [protocol.update("disengaged", True, False) for _ in range(waiting + 1)]
    assert events == ["none"] * min(delay, waiting + 1) + ["takeover"] * (waiting + 1 - delay)
    assert protocol.requests == 1


@given(after=st.integers(1, 20), seq=st.lists(st.booleans(), max_size=60))
def test_reengages_only_after_the_manual_stint_at_a_nominal_verdict(after: int, seq: list) -> None:
    protocol = HandoverProtocol(human_delay=0, reengage_after=after)
    driven = 0
    for nominal in seq:
        driven += 1
        event = protocol.update("manual", False, nominal)
        assert (event == "reengage") == (driven >= after and nominal)
        if event == "reengage":
            driven = 0


def test_no_hand_over_without_a_request_and_reset_forgets() -> None:
    protocol = HandoverProtocol(human_delay=0, reengage_after=1)
    assert {protocol.update("auto", False, True) for _ in range(20)} == {"none"}
    assert protocol.update("disengaged", True, False) == "takeover"
    protocol.reset()
    assert protocol.requests == 0 and protocol.waited is None and protocol.manual_steps == 0
