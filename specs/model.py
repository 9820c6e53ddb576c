"""Building blocks shared by the spec models: requirements, human events, field helpers.

The one guard model is :class:`~deepguard.specs.core.GuardSpec`; the v1 document model
(:mod:`deepguard.specs.v1`) is translated into it.

>>> LaneKeeping(kind="lane_keeping", max_cross_track_error=3.0).max_cross_track_error
3.0
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

#: Guard actions of the paper, in the order a level adds them.
ACTIONS: tuple[str, ...] = (
    "self_healing",
    "lane_departure_warning",
    "speed_reduction",
    "emergency_brake",
    "safe_disengagement",
)
HumanEvent = Literal["none", "takeover", "reengage"]
HUMAN_EVENTS: tuple[str, ...] = ("none", "takeover", "reengage")


def _finite(**constraints: float) -> Any:
    """A strict, finite float field: no ``true`` for 1.0, no ``.inf``/``.nan``."""
    return Field(strict=True, allow_inf_nan=False, **constraints)


class LocatedValueError(ValueError):
    """A validation problem found by a whole-spec check, with the field it belongs to; the
    check that finds several raises the first carrying the others (``also``), and the loader
    reports each at its own field and YAML line.

    >>> err = LocatedValueError("bad", ("levels", 0, "trigger"),
    ...                         also=(LocatedValueError("worse", ("levels", 1, "trigger")),))
    >>> [(str(e), e.loc[1]) for e in err.problems]
    [('bad', 0), ('worse', 1)]
    """

    def __init__(
        self,
        message: str,
        loc: tuple[str | int, ...],
        also: tuple[LocatedValueError, ...] = (),
    ) -> None:
        super().__init__(message)
        self.loc = loc
        self.also = also

    @property
    def problems(self) -> tuple[LocatedValueError, ...]:
        """This problem and the others found with it, in order."""
        return (self, *self.also)

    @classmethod
    def raise_all(cls, problems: list[LocatedValueError]) -> None:
        """Raise ``problems`` as one error (the first carrying the others); nothing if empty."""
        if problems:
            first = problems[0]
            raise cls(str(first), first.loc, also=tuple(problems[1:]))


def unique_actions(actions: tuple[str, ...]) -> tuple[str, ...]:
    """``actions`` unchanged when no action is listed twice (a level's ``actions`` validator).

    >>> unique_actions(("self_healing", "emergency_brake"))
    ('self_healing', 'emergency_brake')
    """
    if len(set(actions)) != len(actions):
        raise ValueError(f"an action is listed twice: {list(actions)}")
    return actions


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class SpeedLimit(_Frozen):
    """Slow to and hold ``target`` m/s: above it throttle 0 and brake >= ``brake``; at or below
    it throttle <= ``hold_throttle``. Resolved per speed zone by the compiler: a restriction."""

    target: Annotated[float, _finite(gt=0)]
    brake: Annotated[float, _finite(gt=0, le=1)] = 0.2
    hold_throttle: Annotated[float, _finite(ge=0, le=1)] = 0.3


class LaneKeeping(_Frozen):
    """SR1-style requirement: |cross-track error| to the lane centre stays within a bound."""

    kind: Literal["lane_keeping"]
    description: str = "The vehicle follows the centre of the lane"
    max_cross_track_error: Annotated[float, _finite(gt=0), Field(description="bound in metres")]


class NoCollision(_Frozen):
    """SR2-style requirement: no collision / out of bound (too many wheels off the road)."""

    kind: Literal["no_collision"]
    description: str = "No collision"
    max_wheels_off_road: Annotated[
        int,
        Field(
            ge=0,
            le=3,
            strict=True,
            description="a violation is more than this many wheels off the road",
        ),
    ] = 3


Requirement = Annotated[LaneKeeping | NoCollision, Field(discriminator="kind")]
