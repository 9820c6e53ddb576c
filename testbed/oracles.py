"""Misbehaviour oracles compiled from the spec's requirements (SR1 lane keeping, SR2 no
collision / out of bound), evaluated on the privileged vehicle state.

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from deepguard.testbed.sim import VehicleState
>>> oracles = oracles_from_spec(load_spec(shipped_spec_path("deepguard")))
>>> st = VehicleState(0, 0, 0, 10, cte=3.5, heading_error=0, progress=0, wheels_on_road=4)
>>> [o.name for o in oracles.check(st)]
['SR1']
"""

from __future__ import annotations

from dataclasses import dataclass

from deepguard.specs import LaneKeeping, NoCollision, Spec

from .errors import TestbedError
from .sim import VehicleState


@dataclass(frozen=True)
class LaneDepartureOracle:
    """SR1: ``|cte| > max_cross_track_error`` is a lane departure."""

    name: str
    requirement: LaneKeeping

    def violated(self, state: VehicleState) -> bool:
        """Whether ``state`` violates the requirement."""
        return abs(state.cte) > self.requirement.max_cross_track_error

    def margin(self, state: VehicleState) -> float:
        """Distance to the violation (metres; negative once violated)."""
        return self.requirement.max_cross_track_error - abs(state.cte)


@dataclass(frozen=True)
class OutOfBoundOracle:
    """SR2: more than ``max_wheels_off_road`` wheels off the road is a collision/out of bound."""

    name: str
    requirement: NoCollision

    def violated(self, state: VehicleState) -> bool:
        """Whether ``state`` violates the requirement."""
        return state.wheels_off_road > self.requirement.max_wheels_off_road

    def margin(self, state: VehicleState) -> float:
        """Wheels still allowed off the road before the violation."""
        return float(self.requirement.max_wheels_off_road - state.wheels_off_road)


Oracle = LaneDepartureOracle | OutOfBoundOracle


class Oracles:
    """All oracles of a spec; ``check(state)`` lists the violated ones."""

    def __init__(self, oracles: list[Oracle]) -> None:
        if not oracles:
            raise TestbedError("a spec without requirements has no oracles")
        self.oracles = oracles

    @property
    def names(self) -> tuple[str, ...]:
        """Requirement names, e.g. ``("SR1", "SR2")``."""
        return tuple(o.name for o in self.oracles)

    def check(self, state: VehicleState) -> list[Oracle]:
        """The oracles whose requirement ``state`` violates."""
        return [o for o in self.oracles if o.violated(state)]

    def crashed(self, state: VehicleState) -> bool:
        """Whether a no-collision requirement is violated (SelfOracle's ``crashed``)."""
        return any(isinstance(o, OutOfBoundOracle) for o in self.check(state))


def oracles_from_spec(spec: Spec) -> Oracles:
    """One oracle per requirement of ``spec`` (bounds read from the requirement models)."""
    out: list[Oracle] = []
    for name, req in spec.requirements.items():
        if isinstance(req, LaneKeeping):
            out.append(LaneDepartureOracle(name, req))
        elif isinstance(req, NoCollision):
            out.append(OutOfBoundOracle(name, req))
        else:  # pragma: no cover - the spec language has only these two kinds today
            raise TestbedError(f"requirement {name!r} of kind {req.kind!r} has no oracle")
    return Oracles(out)
