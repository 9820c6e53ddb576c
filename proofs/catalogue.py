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
30

The statements are written in the terms of the paper's one-score guard (levels L1/L2/L3, bands
N < B1 < B2 < B3); :func:`describe` words a property in a v2 spec's own level and band names,
as ``deepguard check`` prints it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

if TYPE_CHECKING:
    from deepguard.specs import GuardSpec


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
    Property(
        "resume_evidence",
        "8",
        "with a resume rule, the ADS gets control back (a step from MANUAL or DISENGAGED into "
        "an automatic state) only on a re-engage at a step of evidence — every decisive signal "
        "and every calm signal of the rule in band N, no fault, no demand for the top level — "
        "after at least resume.after consecutive such steps in MANUAL (the re-engage "
        "included), and resume.after is at least 0.5 s of steps",
    ),
    Property(
        "resume_capped",
        "8",
        "the step that resumes the ADS, and every later step while some advisory signal is "
        "above N or faulted (no takeover), outputs at least the resume cap in its speed zone: "
        "above the cap's target throttle 0 and the cap's brake (a resume never releases the "
        "brake while the car moves above the cap), at or below it the hold throttle",
    ),
    Property(
        "resume_restops",
        "8",
        "after a resume, until NOMINAL is entered again (no takeover), a decisive signal at "
        "its top band, whatever the other signals, is answered that very step by a brake step "
        "into a level that protects every requirement the signal decides",
    ),
)
PROPERTY_IDS: tuple[str, ...] = tuple(p.id for p in CATALOGUE)


# --------------------------------------------------------------------------- spec wording
def describe(prop: Property, spec: GuardSpec) -> str:
    """``prop``'s statement in ``spec``'s own terms: a v1 spec (levels L1/L2/L3, one score in
    bands N < B1 < B2 < B3) gets the catalogue's statement; a v2 spec its level names, its
    signals' band names and its triggers instead. Wording only: the decision is the same.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> nested = next(p for p in CATALOGUE if p.id == "nested_actions")
    >>> describe(nested, load_spec(shipped_spec_path())) == nested.statement
    True
    >>> describe(nested, load_spec(shipped_spec_path("deepguard-aware")))
    'guard actions are nested: actions(caution) ⊆ actions(ease) ⊆ actions(slow) ⊆ actions(stop)'
    """
    if spec.spec_version == 1:
        return prop.statement
    wording = _V2_WORDING.get(prop.id)
    return prop.statement if wording is None else wording(_Terms(spec))


class _Terms:
    """The words of one v2 spec the statements use."""

    def __init__(self, spec: GuardSpec) -> None:
        names = [lv.name for lv in spec.levels]
        self.first, self.top = names[0], names[-1]
        self.below_top = names[:-1]
        self.chain = " ⊆ ".join(f"actions({n})" for n in names)
        self.heals = "self_healing" in spec.levels[0].actions and len(names) > 1
        self.heal_unless = spec.levels[0].heal_unless
        self.decisive = [
            f"{name} at {signal.zones[-1]}"
            for name, signal in spec.signals.items()
            if signal.role == "decisive"
        ]
        self.resume = spec.resume

    @property
    def recovering(self) -> str:
        """The levels below the top, as "a, b or c" (``"no level"`` when there is none)."""
        return _either(self.below_top, "or") if self.below_top else "no level"


def _either(words: list[str], last: str) -> str:
    """``a``, ``a or b``, ``a, b or c``."""
    return words[0] if len(words) == 1 else f"{', '.join(words[:-1])} {last} {words[-1]}"


def _condition_text(cond: object) -> str:
    """A trigger as written: ``'cte >= B3'``, ``any of (...)``, ``all of (...)``."""
    if isinstance(cond, str):
        return cond
    for key in ("any", "all"):
        parts = getattr(cond, key, None)
        if parts is not None:
            return f"{key} of ({', '.join(_condition_text(c) for c in parts)})"
    return str(cond)


def _bounded_healing(t: _Terms) -> str:
    if not t.heals:
        return (
            f"self-healing stays short: {t.first} does not list self_healing, so the guard has "
            "no self-healing state and no step ends in one (the bounds on self-healing "
            "episodes hold vacuously)"
        )
    unless = (
        f"; a step on which {t.first}'s heal_unless ({_condition_text(t.heal_unless)}) holds "
        "never ends in a self-healing state"
        if t.heal_unless is not None
        else ""
    )
    return (
        "self-healing stays short, also under intermittent anomalies: a self-healing episode "
        f"(from entering {t.first}'s self-healing states until leaving them) starts only from "
        "NOMINAL, answers at most warning_after anomalous steps with self-healing and returns "
        f"to NOMINAL only after max({t.first}'s recover_after, 0.5 s) consecutive calm steps "
        f"(every signal at N, no fault, no takeover){unless}"
    )


def _decisive(t: _Terms) -> str:
    which = f" ({_either(t.decisive, 'and')})" if t.decisive else " (this spec declares none)"
    return (
        "in every automatic or disengaged state and every speed zone, a decisive signal at its "
        f"top band{which} alone (every other signal at N, no fault, no human event) is answered "
        "that very step by a brake step into a level that protects every requirement the "
        "signal decides; and every requirement is decided by some decisive signal"
    )


_V2_WORDING: dict[str, Callable[[_Terms], str]] = {
    "transparency": lambda t: (
        "from NOMINAL, a nominal symbol (every signal at N, no fault, no human event) keeps "
        "NOMINAL and outputs the identity edit: under nominal verdicts O' = O"
    ),
    "no_deescalation_under_anomaly": lambda t: (
        f"while the signals' bands trigger a level ({t.first} or above) and no human takes "
        "over, the level never decreases"
    ),
    "nested_actions": lambda t: f"guard actions are nested: {t.chain}",
    "actions_applied": lambda t: (
        "every transition into a state of a level outputs an edit at least as restrictive as "
        "that level's declared actions"
        + (f" ({t.first}'s self-healing states excepted)" if t.heals else "")
    ),
    "level_response": lambda t: (
        "in every automatic or disengaged state, a symbol without a takeover leads to at least "
        "the level the spec's triggers assign to its signals' bands (after the fault mapping)"
    ),
    "bounded_healing": _bounded_healing,
    "decisive_signals": _decisive,
    "same_step_reaction": lambda t: (
        f"a symbol whose bands trigger {t.top} (or a fault that demands it) yields, in that "
        "very step, throttle 0 and brake at least the emergency floor (in every automatic or "
        "disengaged state, no takeover)"
    ),
    "absolute_floors": lambda t: (
        f"no spec lowers the absolute floors: the top level ({t.top}) and every action named "
        "emergency_brake output throttle 0 and brake at least 0.5 in every speed zone, and "
        "stop_speed is at most 1.0 m/s"
    ),
    "bounded_recovery": lambda t: (
        f"from every state of {t.recovering} (self-healing states aside: they edit nothing, "
        "and bounded_healing judges how they end), the level's recover_after consecutive "
        "nominal symbols reach NOMINAL (a latched level aside)"
    ),
    "recovery_dwell": lambda t: (
        f"once {t.recovering} acts (its state entered on an anomalous step; self-healing a "
        "transient from NOMINAL aside), the level holds until its recover_after consecutive "
        "calm steps (every signal at N, no fault, no takeover) have passed"
    ),
    "handover_exit": lambda t: (
        f"DISENGAGED is left only by a human event; {t.top} is left only towards DISENGAGED "
        "or MANUAL (no self-healing back into driving, and a re-engage does not cancel the "
        "latch)"
    ),
    "safe_disengagement": lambda t: (
        f"when {t.top} lists safe_disengagement: in every {t.top} state, a stopped step "
        "without a human event requests the hand-over, with throttle 0 and brake at least the "
        "emergency floor"
    ),
    "outcome_safety": lambda t: (
        "along every input sequence from NOMINAL without a takeover event, every step whose "
        f"bands trigger {t.top}, or with a faulted verdict, while the vehicle moves outputs "
        "throttle 0 and brake at least the emergency floor, whatever state the machine is in"
    ),
    "resume_evidence": lambda t: _resume_evidence(t),
    "resume_capped": lambda t: _resume_capped(t),
    "resume_restops": lambda t: (
        "the spec has no resume rule: this property holds vacuously"
        if t.resume is None
        else f"after a resume, until NOMINAL is entered again (no takeover), "
        f"{_either(t.decisive, 'or') if t.decisive else 'a decisive signal at its top band'}, "
        "whatever the other signals, is answered that very step by a brake step into a level "
        "that protects every requirement it decides"
    ),
}
assert set(_V2_WORDING) <= set(PROPERTY_IDS), "wording only for catalogue entries"


def _resume_evidence(t: _Terms) -> str:
    rule = t.resume
    if rule is None:
        return (
            "the spec has no resume rule: the ADS gets control back only by a re-engage "
            "(reengage_safe), and this property holds vacuously"
        )
    calm = ", ".join(rule.calm) if rule.calm else "every decisive signal"
    return (
        f"the ADS gets control back (a step from MANUAL or DISENGAGED into an automatic state) "
        f"only on a re-engage after {rule.after} consecutive steps of evidence in MANUAL (the "
        f"re-engage included; {calm} and every decisive signal at N, no fault, no step that "
        f"triggers {t.top}), and {rule.after} steps are at least 0.5 s"
    )


def _resume_capped(t: _Terms) -> str:
    rule = t.resume
    if rule is None:
        return "the spec has no resume rule: this property holds vacuously"
    cap = rule.speed_cap
    return (
        "the step that resumes the ADS, and every later step while some advisory signal is "
        f"above N or faulted (no takeover), is capped: above {cap.target:g} m/s throttle 0 and "
        f"brake at least {cap.brake:g}, at or below it throttle at most {cap.hold_throttle:g}"
    )
