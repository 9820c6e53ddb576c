"""Oracles come from the spec's requirement models, not hard-coded bounds."""

from __future__ import annotations

import pytest

from deepguard.specs import LaneKeeping, NoCollision
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.oracles import Oracles, oracles_from_spec
from deepguard.testbed.sim import VehicleState


def _state(cte: float = 0.0, on: int = 4) -> VehicleState:
    return VehicleState(0, 0, 0, 10, cte=cte, heading_error=0, progress=0, wheels_on_road=on)


def test_paper_spec_oracles(spec) -> None:
    o = oracles_from_spec(spec)
    assert o.names == ("SR1", "SR2")
    bound = spec.requirements["SR1"].max_cross_track_error
    assert o.check(_state(cte=bound * 0.99)) == []
    assert [x.name for x in o.check(_state(cte=-bound * 1.01))] == ["SR1"]
    assert [x.name for x in o.check(_state(cte=9, on=0))] == ["SR1", "SR2"]
    assert o.check(_state(on=1)) == []  # three wheels off is still allowed (max 3)
    assert o.crashed(_state(on=0)) and not o.crashed(_state(on=1))


def test_bounds_follow_the_spec(spec) -> None:
    reqs = dict(spec.requirements)
    reqs["SR1"] = LaneKeeping(kind="lane_keeping", max_cross_track_error=1.0)
    reqs["SR2"] = NoCollision(kind="no_collision", max_wheels_off_road=1)
    o = oracles_from_spec(spec.model_copy(update={"requirements": reqs}))
    assert [x.name for x in o.check(_state(cte=1.5))] == ["SR1"]
    assert [x.name for x in o.check(_state(on=2))] == ["SR2"]
    assert o.oracles[0].margin(_state(cte=0.25)) == pytest.approx(0.75)


def test_no_oracles_is_an_error() -> None:
    with pytest.raises(TestbedError):
        Oracles([])
