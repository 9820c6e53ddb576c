"""SPIN decides the properties issue 19 added (and the four it sharpened) like the checker.

Every case is a small v2 spec (one signal, a 24-state machine) changed in one place so that it
violates one property; the built-in checker and :func:`~deepguard.proofs.spin.check_with_spin`
must both report it, with counterexamples of the same length. Properties a correct compiler
never breaks (re-engage, the top level's exit, self-healing episodes) are broken by the spec's
own ``overrides``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Any

import pytest
import yaml

from deepguard.enforcer import compile_spec
from deepguard.proofs.checker import check
from deepguard.proofs.spin import check_with_spin, spin_available
from deepguard.specs import spec_from_data

pytestmark = pytest.mark.skipif(not spin_available(), reason="SPIN (Debian: spin) not installed")

BASE: dict[str, Any] = yaml.safe_load(
    """
spec_version: 2
name: small
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
  SR2: {kind: no_collision, max_wheels_off_road: 3}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
actions:
  firm: {max_throttle: 0.0, min_brake: 0.3}
levels:
  - name: warn
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
timing: {warning_after: 2, recover_after: 5, fps: 10.0}
"""
)
HEAL = ["self_healing", "lane_departure_warning"]
BRAKE = [*HEAL, "speed_reduction", "emergency_brake"]


def variant(*changes: Callable[[dict[str, Any]], object]) -> dict[str, Any]:
    """A copy of :data:`BASE` with ``changes`` applied in order."""
    document = copy.deepcopy(BASE)
    for change in changes:
        change(document)
    return document


def level(index: int, **fields: Any) -> Callable[[dict[str, Any]], object]:
    return lambda d: d["levels"][index].update(fields)


def overrides(*items: dict[str, Any]) -> Callable[[dict[str, Any]], object]:
    return lambda d: d.update(overrides=list(items))


CASES: dict[str, tuple[str, dict[str, Any]]] = {
    # the second level asks for nothing more than the first
    "levels_restrict": ("levels_restrict", variant(level(1, actions=HEAL))),
    # a weak emergency brake: below the absolute floor, and the hand-over while moving after a
    # stop no longer brakes
    "absolute_floors": (
        "absolute_floors",
        variant(
            lambda d: d["actions"].update(emergency_brake={"max_throttle": 0.0, "min_brake": 0.3})
        ),
    ),
    "handover_brakes": (
        "handover_brakes",
        variant(
            lambda d: d["actions"].update(emergency_brake={"max_throttle": 0.0, "min_brake": 0.3})
        ),
    ),
    # a braking level that recovers after 0.3 s
    "dwell_floor": (
        "dwell_floor",
        variant(
            level(1, actions=[*HEAL, "speed_reduction", "firm"], recover_after=3),
            level(2, actions=[*BRAKE, "firm", "safe_disengagement"]),
        ),
    ),
    # a cut point at the requirement's limit
    "measured_cuts": (
        "measured_cuts",
        variant(
            lambda d: d["signals"]["novelty"].update(
                measures="SR1", cuts={"B1": 1.0, "B2": 2.0, "B3": 3.0}
            )
        ),
    ),
    # a decisive signal whose top band alone only warns
    "decisive_signals": (
        "decisive_signals",
        variant(
            lambda d: d["signals"].update(cte={"cuts": {"B1": 0.5}}),
            level(0, trigger={"any": ["novelty >= B1", "cte >= B1"]}),
        ),
    ),
    # the only signal is advisory: no evidence alone ever stops the car (decided on the spec)
    "decisive_signals-undecided": (
        "decisive_signals",
        variant(lambda d: d["signals"]["novelty"].update(role="advisory")),
    ),
    # a re-engage under B3 hands the car back into NOMINAL
    "reengage_safe": (
        "reengage_safe",
        variant(
            overrides(
                {"from": "MANUAL", "to": "NOMINAL", "bands": {"novelty": "B3"}, "human": "reengage"}
            )
        ),
    ),
    # a re-engage cancels the top level's latch
    "handover_exit": (
        "handover_exit",
        variant(
            overrides(
                {"from": "stop", "to": "NOMINAL", "bands": {"novelty": "N"}, "human": "reengage"}
            )
        ),
    ),
    # the third anomalous step of an episode starts it again: it never ends
    "bounded_healing-count": (
        "bounded_healing",
        variant(overrides({"from": "warn.heal2", "to": "warn.heal1", "bands": {"novelty": "B1"}})),
    ),
    # an episode forgotten after two calm steps, not five
    "bounded_healing-forget": (
        "bounded_healing",
        variant(overrides({"from": "warn.heal1.c1", "to": "NOMINAL", "bands": {"novelty": "N"}})),
    ),
    # a higher speed zone leads to a lower level (the product order)
    "escalation_order-speed": (
        "escalation_order",
        variant(
            lambda d: d.update(vehicle={"speed_cuts": [15.0]}),
            level(1, trigger={"any": ["novelty >= B2", {"all": ["novelty >= B1", "speed <= 15"]}]}),
        ),
    ),
    # a level only a monitor fault leads to (its trigger is the top level's)
    "reachability-fault": (
        "reachability",
        variant(
            lambda d: d["signals"]["novelty"].update(fault_band="N"),
            lambda d: d.update(fault_level="limp"),
            lambda d: d["levels"].insert(
                2,
                {
                    "name": "limp",
                    "trigger": "novelty >= B3",
                    "protects": ["SR1", "SR2"],
                    "actions": BRAKE,
                },
            ),
        ),
    ),
}


def test_the_base_spec_is_proved_by_both() -> None:
    automaton = compile_spec(spec_from_data(BASE))
    assert check(automaton).holds and check_with_spin(automaton).holds


@pytest.mark.parametrize("case", CASES)
def test_spin_and_the_checker_report_the_violation(case: str) -> None:
    prop, document = CASES[case]
    automaton = compile_spec(spec_from_data(document))
    ours, spins = check(automaton), check_with_spin(automaton, [prop])
    assert prop in ours.violated, ours.violated
    assert spins.violated == (prop,), spins.result(prop).render()
    assert len(spins.result(prop).trace) == len(ours.result(prop).trace)
    if prop == "reachability":  # decided on the walks: the checker's words
        assert spins.result(prop).message == ours.result(prop).message
