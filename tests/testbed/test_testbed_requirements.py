"""Requirement checks come from the spec's requirement models, not hard-coded bounds."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.specs import LaneKeeping, NoCollision
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.requirements import (
    LaneDepartureCheck,
    RequirementChecks,
    checks_from_spec,
)
from deepguard.testbed.sim import VehicleState


def _state(cte: float = 0.0, on: int = 4) -> VehicleState:
    return VehicleState(0, 0, 0, 10, cte=cte, heading_error=0, progress=0, wheels_on_road=on)


def test_paper_spec_checks(spec) -> None:
    checks = checks_from_spec(spec)
    assert checks.names == ("SR1", "SR2")
    bound = spec.requirements["SR1"].max_cross_track_error
    assert checks.violated(_state(cte=bound * 0.99)) == []
    assert [x.name for x in checks.violated(_state(cte=-bound * 1.01))] == ["SR1"]
    assert [x.name for x in checks.violated(_state(cte=9, on=0))] == ["SR1", "SR2"]
    assert checks.violated(_state(on=1)) == []  # three wheels off is still allowed (max 3)
    assert checks.crashed(_state(on=0)) and not checks.crashed(_state(on=1))


def test_bounds_follow_the_spec(spec) -> None:
    reqs = dict(spec.requirements)
    reqs["SR1"] = LaneKeeping(kind="lane_keeping", max_cross_track_error=1.0)
    reqs["SR2"] = NoCollision(kind="no_collision", max_wheels_off_road=1)
    checks = checks_from_spec(spec.model_copy(update={"requirements": reqs}))
    assert [x.name for x in checks.violated(_state(cte=1.5))] == ["SR1"]
    assert [x.name for x in checks.violated(_state(on=2))] == ["SR2"]
    assert checks.checks[0].margin(_state(cte=0.25)) == pytest.approx(0.75)


@given(
    bound=st.floats(0.1, 10.0),
    cte=st.floats(-20.0, 20.0, allow_nan=False),
)
def test_lane_departure_is_a_negative_margin(bound: float, cte: float) -> None:
    check = LaneDepartureCheck("SR1", LaneKeeping(kind="lane_keeping", max_cross_track_error=bound))
    assert check.violated(_state(cte=cte)) == (check.margin(_state(cte=cte)) < 0)


def test_no_requirements_is_an_error() -> None:
    with pytest.raises(TestbedError):
        RequirementChecks([])
