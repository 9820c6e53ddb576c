"""What a set of a spec's actions does to the command in a speed zone: the restriction
semantics of actions (throttle cap, brake floor, flags; a ``speed_limit`` per zone), read by the
compiler, the prover's facts and the whole-spec checks.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .core import GuardSpec


def action_restriction(
    spec: GuardSpec, actions: tuple[str, ...], speed: int
) -> tuple[float, float, bool, bool]:
    """The restriction a set of actions asks for in speed zone ``speed``:
    ``(max_throttle, min_brake, warning, handover)``. A speed limit brakes in the zones above
    its target (``speed > target``) and caps the throttle at or below it.

    >>> from deepguard.specs import GuardSpec
    >>> spec = GuardSpec.model_validate({"spec_version": 2, "name": "s",
    ...     "requirements": {"R": {"kind": "no_collision"}}, "signals": {"x": {"cuts": {"B": 1.0}}},
    ...     "actions": {"to10": {"speed_limit": {"target": 10.0}}},
    ...     "levels": [{"name": "a", "trigger": "x >= B", "protects": ["R"],
    ...                 "actions": ["to10", "emergency_brake"]}]})
    >>> spec.speed_cuts
    (0.5, 10.0)
    >>> action_restriction(spec, ("to10",), 2), action_restriction(spec, ("to10",), 1)
    ((0.0, 0.2, False, False), (0.3, 0.0, False, False))
    """
    cap, floor, warning, handover = 1.0, 0.0, False, False
    cuts = spec.speed_cuts
    for name in actions:
        action = spec.action(name)
        if action is None:
            continue
        cap, floor = min(cap, action.max_throttle), max(floor, action.min_brake)
        warning, handover = warning or action.warning, handover or action.handover
        limit = action.speed_limit
        if limit is not None:
            if speed > cuts.index(limit.target):  # zone j > t is speed > cut t
                cap, floor = 0.0, max(floor, limit.brake)
            else:
                cap = min(cap, limit.hold_throttle)
    return cap, floor, warning, handover
