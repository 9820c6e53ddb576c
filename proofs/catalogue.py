"""The property catalogue: what the checker proves about every compiled guard.

Each entry has an id, the group of the catalogue it belongs to (the § column of
``docs/properties.md``: 1 transparency ... 6 no dead parts, 7 = outcome-level, added by issue
10) and one sentence a safety reviewer can check. ``docs/properties.md`` is the reference that
explains every entry; :mod:`deepguard.proofs.checker` decides them on the networkx graph and
:mod:`deepguard.proofs.oracle` decides them again, independently, on the runtime table.
Issue 19 added the properties that judge the spec itself, not only the machine against it
(decisive signals, absolute floors, hand-over braking, levels that restrict, dwell, re-engage,
measured cuts) and sharpened four (product-order escalation, self-healing episodes, exit of
the top level, fault-free reachability).

>>> [p.id for p in CATALOGUE if p.catalogue == "7"]
['outcome_safety', 'measured_cuts']
>>> len(PROPERTY_IDS)
27
"""

from __future__ import annotations

from typing import NamedTuple


class Property(NamedTuple):
    """One entry of the catalogue."""

    id: str
    catalogue: str
    statement: str


CATALOGUE: tuple[Property, ...] = (
    Property(
        "transparency",
        "1",
        "from NOMINAL, a nominal symbol (band N, no fault, no human event) keeps NOMINAL and "
        "outputs the identity edit: under nominal verdicts O' = O",
    ),
    Property(
        "escalation_order",
        "2a",
        "in every state, a higher band on any signal or a higher speed zone (all else equal) "
        "never leads to a lower level: escalation is monotone in the product order",
    ),
    Property(
        "no_deescalation_under_anomaly",
        "2b",
        "while the band is above N (and no human takes over) the level never decreases",
    ),
    Property(
        "nested_actions",
        "2c",
        "guard actions are nested: actions(L1) ⊆ actions(L2) ⊆ actions(L3)",
    ),
    Property(
        "restrictiveness",
        "2c",
        "edits get no less restrictive with the level: every edit output at a higher level "
        "caps throttle, floors brake and flags at least as much as every edit at a lower level",
    ),
    Property(
        "levels_restrict",
        "2c",
        "in every speed zone every level's declared edit is strictly more restrictive than the "
        "level below it (the first level's than the identity), and every action a level lists "
        "changes the command in every speed zone",
    ),
    Property(
        "actions_applied",
        "2c",
        "every transition into a state of level n (L1's self-healing states excepted) outputs "
        "an edit at least as restrictive as level n's declared actions",
    ),
    Property(
        "level_response",
        "2d",
        "in every automatic or disengaged state, a symbol without a takeover leads to at least "
        "the level the spec's triggers assign to its band (after the fault mapping)",
    ),
    Property(
        "bounded_healing",
        "2e",
        "self-healing stays short, also under intermittent anomalies: a self-healing episode "
        "(from entering L1's self-healing states until leaving them) starts only from NOMINAL, "
        "answers at most warning_after anomalous steps with self-healing and returns to "
        "NOMINAL only after max(the first level's recover_after, 0.5 s) consecutive calm steps; "
        "a step at or above the warn cut (B1+) never ends in a self-healing state",
    ),
    Property(
        "decisive_signals",
        "2f",
        "in every automatic or disengaged state and every speed zone, a decisive signal at its "
        "top band alone (every other signal N, no fault, no human event) is answered that very "
        "step by a brake step into a level that protects every requirement the signal decides; "
        "and every requirement is decided by some decisive signal",
    ),
    Property(
        "same_step_reaction",
        "3",
        "band B3 (or a fault mapped to it) yields, in that very step, throttle 0 and brake at "
        "least the emergency floor (in every automatic or disengaged state, no takeover)",
    ),
    Property(
        "fail_safe_fault",
        "3",
        "a monitor fault yields, in that very step, throttle 0 and brake at least the emergency "
        "floor, from every state and whatever the band, unless the step hands the car to the "
        "human (MANUAL)",
    ),
    Property(
        "absolute_floors",
        "3",
        "no spec lowers the absolute floors: the top level and every action named "
        "emergency_brake output throttle 0 and brake at least 0.5 in every speed zone, and "
        "stop_speed is at most 1.0 m/s",
    ),
    Property(
        "handover_brakes",
        "3",
        "every step on which the vehicle moves and the output requests the hand-over is a brake "
        "step (throttle 0, brake at least the emergency floor)",
    ),
    Property(
        "determinism_totality",
        "4",
        "every state has exactly one transition for every input symbol",
    ),
    Property(
        "bounded_recovery",
        "5",
        "from every L1/L2 state (self-healing states aside: they edit nothing, and "
        "bounded_healing judges how they end), recover_after consecutive nominal symbols reach "
        "NOMINAL",
    ),
    Property(
        "recovery_dwell",
        "5",
        "once L1 or L2 acts (its state entered on an anomalous step; self-healing a transient "
        "from NOMINAL aside), the level holds until recover_after consecutive calm steps "
        "(band N, no fault, no takeover) have passed",
    ),
    Property(
        "dwell_floor",
        "5",
        "every recovering level whose edit brakes in some speed zone holds for at least 0.5 s "
        "of calm steps (recover_after / fps), and no level recovers after fewer calm steps than "
        "a level below it (a latched level never recovers)",
    ),
    Property(
        "handover_exit",
        "5",
        "DISENGAGED is left only by a human event; L3 is left only towards DISENGAGED or MANUAL "
        "(no self-healing back into driving, and a re-engage does not cancel the latch)",
    ),
    Property(
        "manual_only_by_takeover",
        "5",
        "MANUAL (commands pass through unedited) is entered only on a takeover event: no other "
        "symbol leads from an automatic or disengaged state into MANUAL",
    ),
    Property(
        "takeover_honoured",
        "5",
        "a takeover event leads into MANUAL from every state: the human who takes over gets "
        "control",
    ),
    Property(
        "reengage_safe",
        "5",
        "MANUAL is left only by a re-engage event, and a re-engage that leaves MANUAL lands in a "
        "state of at least the level its symbol demands (the ADS never gets control back "
        "silently, nor into a danger it is not guarded against)",
    ),
    Property(
        "safe_disengagement",
        "5",
        "when L3 lists safe_disengagement: in every level-3 state, a stopped step without a human "
        "event requests the hand-over, with throttle 0 and brake at least the emergency floor",
    ),
    Property(
        "reachability",
        "6",
        "every declared level and every state of the machine is reachable from NOMINAL on "
        "fault-free inputs (a level reached only through a monitor fault is dead in nominal "
        "operation)",
    ),
    Property(
        "no_deadlock",
        "6",
        "NOMINAL can be reached again from every reachable state",
    ),
    Property(
        "outcome_safety",
        "7",
        "along every input sequence from NOMINAL without a takeover event, every step with a B3 "
        "or faulted verdict while the vehicle moves outputs throttle 0 and brake at least the "
        "emergency floor, whatever state the machine is in",
    ),
    Property(
        "measured_cuts",
        "7",
        "a signal that declares the requirement it measures (measures: SR1) has every cut point "
        "below that requirement's limit, so the guard acts before the requirement breaks",
    ),
)
PROPERTY_IDS: tuple[str, ...] = tuple(p.id for p in CATALOGUE)
