"""Requirement checks compiled from the spec's requirements (SR1 lane keeping, SR2 no
collision / out of bound), evaluated on the privileged vehicle state: they decide when a run
misbehaved. (Not to be confused with :mod:`deepguard.proofs.oracle`, the proofs' independent
oracle.)

>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from deepguard.testbed.sim import VehicleState
>>> checks = checks_from_spec(load_spec(shipped_spec_path("deepguard")))
>>> st = VehicleState(0, 0, 0, 10, cte=3.5, heading_error=0, progress=0, wheels_on_road=4)
>>> [c.name for c in checks.violated(st)]
['SR1']
"""

from __future__ import annotations

from dataclasses import dataclass

from deepguard.specs import GuardSpec, LaneKeeping, NoCollision

from .errors import TestbedError
from .sim import VehicleState


@dataclass(frozen=True)
class LaneDepartureCheck:
    """SR1: ``|cte| > max_cross_track_error`` is a lane departure.

    >>> check = LaneDepartureCheck("SR1", LaneKeeping(kind="lane_keeping", max_cross_track_error=3))
    >>> st = VehicleState(0, 0, 0, 10, cte=0.5, heading_error=0, progress=0, wheels_on_road=4)
    >>> check.violated(st), check.margin(st) > 0
    (False, True)
    """

    name: str
    requirement: LaneKeeping

    def violated(self, state: VehicleState) -> bool:
        """Whether ``state`` violates the requirement."""
        return abs(state.cte) > self.requirement.max_cross_track_error

    def margin(self, state: VehicleState) -> float:
        """Distance to the violation (metres; negative once violated)."""
        return self.requirement.max_cross_track_error - abs(state.cte)


@dataclass(frozen=True)
class OutOfBoundCheck:
    """SR2: more than ``max_wheels_off_road`` wheels off the road is a collision/out of bound.

    >>> check = OutOfBoundCheck("SR2", NoCollision(kind="no_collision", max_wheels_off_road=3))
    >>> st = VehicleState(0, 0, 0, 10, cte=9.0, heading_error=0, progress=0, wheels_on_road=0)
    >>> check.violated(st), check.margin(st)
    (True, -1.0)
    """

    name: str
    requirement: NoCollision

    def violated(self, state: VehicleState) -> bool:
        """Whether ``state`` violates the requirement."""
        return state.wheels_off_road > self.requirement.max_wheels_off_road

    def margin(self, state: VehicleState) -> float:
        """Wheels still allowed off the road before the violation."""
        return float(self.requirement.max_wheels_off_road - state.wheels_off_road)


#: The check of one requirement.
RequirementCheck = LaneDepartureCheck | OutOfBoundCheck


class RequirementChecks:
    """The checks of all requirements of a spec; ``violated(state)`` lists the failing ones."""

    def __init__(self, checks: list[RequirementCheck]) -> None:
        if not checks:
            raise TestbedError("a spec without requirements has nothing to check")
        self.checks = checks

    @property
    def names(self) -> tuple[str, ...]:
        """Requirement names, e.g. ``("SR1", "SR2")``."""
        return tuple(c.name for c in self.checks)

    def violated(self, state: VehicleState) -> list[RequirementCheck]:
        """The checks whose requirement ``state`` violates."""
        return [c for c in self.checks if c.violated(state)]

    def crashed(self, state: VehicleState) -> bool:
        """Whether a no-collision requirement is violated (SelfOracle's ``crashed``)."""
        return any(isinstance(c, OutOfBoundCheck) for c in self.violated(state))


def checks_from_spec(spec: GuardSpec) -> RequirementChecks:
    """One check per requirement of ``spec`` (bounds read from the requirement models)."""
    out: list[RequirementCheck] = []
    for name, req in spec.requirements.items():
        if isinstance(req, LaneKeeping):
            out.append(LaneDepartureCheck(name, req))
        elif isinstance(req, NoCollision):
            out.append(OutOfBoundCheck(name, req))
        else:  # pragma: no cover - the spec language has only these two kinds today
            raise TestbedError(f"requirement {name!r} of kind {req.kind!r} has no check")
    return RequirementChecks(out)
