"""The oracle's reader of v1 specs (one score, bands N/B1/B1+/B2/B3, levels L1-L3).

Delete this module, and the one call of :func:`read_spec_v1` in :mod:`deepguard.proofs.oracle`,
when issue 18 item 1 lands: v1 specs then load into the v2 model and
:func:`~deepguard.proofs.oracle_reading.read_spec_v2` reads them. Like the v2 reader it reads
the spec itself (triggers, the fault band, actions and their parameters, timing), not the
checker's facts.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> reading = read_spec_v1(compile_spec(load_spec(shipped_spec_path())))
>>> reading.top_level, reading.recovery_bounds, sorted(reading.healing_states)[:1]
(3, {1: 25, 2: 25}, ['L1.heal1'])
"""

from __future__ import annotations

from deepguard.enforcer import Automaton, Command

from .oracle_reading import NO_HUMAN_EVENT, SAFE_DISENGAGEMENT, SELF_HEALING, Asked, SpecReading

#: v1 bands, lowest first; the warn zone ``B1+`` ranks with B1 but never self-heals
_BAND_ORDER = ("N", "B1", "B2", "B3")
_WARN_ZONE = "B1+"
_LEVELS = (1, 2, 3)
_TOP_LEVEL = 3
#: actions that restrict the command, with their spec parameters (in ``spec.actions``)
_RESTRICTING_ACTIONS = ("speed_reduction", "emergency_brake")


def _rank(zone: str) -> int:
    """The rank of a v1 band (``B1+`` ranks with ``B1``)."""
    return _BAND_ORDER.index(zone.rstrip("+"))


def read_spec_v1(automaton: Automaton) -> SpecReading:
    """Read a v1 automaton's spec (and the symbols of its alphabet) into a
    :class:`~deepguard.proofs.oracle_reading.SpecReading`.

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> automaton = compile_spec(load_spec(shipped_spec_path()))
    >>> reading = read_spec_v1(automaton)
    >>> automaton.describe_symbol(12), reading.demanded_level[12], reading.heal_forbidden[12]
    ('B1', 1, False)
    """
    spec, alphabet, zones = automaton.spec, automaton.alphabet, automaton.zones
    levels = spec.levels
    fault_zone = zones.index(spec.timing.fault_band)
    top_zone = len(zones) - 1
    triggers = [(n, _rank(levels.by_number(n).trigger)) for n in _LEVELS]
    wanted = [max([n for n, r in triggers if r <= _rank(zone)] or [0]) for zone in zones]
    read_zone = [max(s.zone, fault_zone) if s.fault else s.zone for s in alphabet]
    params = spec.actions

    def asks(number: int, _zone: int, probe: Command) -> Asked:
        actions = levels.by_number(number).actions
        throttle, brake = probe.throttle, probe.brake
        for action in _RESTRICTING_ACTIONS:
            if action in actions:
                p = getattr(params, action)
                throttle, brake = min(throttle, p.max_throttle), max(brake, p.min_brake)
        return Asked(throttle, brake, "lane_departure_warning" in actions, False)

    heal_bound = spec.timing.warning_after
    heals = SELF_HEALING in levels.L1.actions
    return SpecReading(
        demanded_level=tuple(wanted[z] for z in read_zone),
        nominal=tuple(s.zone == 0 and not s.fault and s.human == NO_HUMAN_EVENT for s in alphabet),
        anomalous=tuple(z > 0 for z in read_zone),
        top_demanded=tuple(z == top_zone for z in read_zone),
        dangerous=tuple(s.zone == top_zone or s.fault for s in alphabet),
        heal_forbidden=tuple(zones[z] == _WARN_ZONE for z in read_zone),
        speed_context=(0,) * len(alphabet),
        band_raises=tuple(
            (a, b)
            for a, low in enumerate(alphabet)
            for b, high in enumerate(alphabet)
            if low.zone < high.zone and low[1:] == high[1:]
        ),
        level_actions=tuple(levels.by_number(n).actions for n in _LEVELS),
        asks=asks,
        brake_floor=params.emergency_brake.min_brake,
        heal_bound=heal_bound,
        recovery_bounds={1: spec.timing.recover_after, 2: spec.timing.recover_after},
        disengages=SAFE_DISENGAGEMENT in levels.by_number(_TOP_LEVEL).actions,
        healing_states=frozenset(f"L1.heal{k}" for k in range(1, heal_bound + 1) if heals),
    )
