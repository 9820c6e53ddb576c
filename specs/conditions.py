"""Trigger conditions of the spec language: atoms over signal bands and speed, ``all``/``any``.

An atom is ``SIGNAL >= BAND`` (the signal's band is BAND or higher), ``SIGNAL < BAND`` (strictly
below BAND), ``speed > CUT`` or ``speed <= CUT`` (CUT one of the spec's speed cut points).
Conditions nest with ``{all: [...]}`` and ``{any: [...]}``. A compiled condition is a tuple:
``("band", signal index, band index)``, ``("below", signal index, band index)``,
``("speed>", 0, zone)``, ``("speed<=", 0, zone)``, ``("all", ...)``, ``("any", ...)``.

>>> holds(("all", ("band", 0, 1), ("below", 0, 3)), (2,), 0)
True
"""

from __future__ import annotations

import re
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import BaseModel, ConfigDict, Field

from .model import LocatedValueError

if TYPE_CHECKING:
    from .core import GuardSpec

_ATOM = re.compile(r"^\s*([A-Za-z][A-Za-z0-9_-]*)\s*(>=|>|<=|<)\s*([A-Za-z0-9_.+-]+)\s*$")


class _Frozen(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", populate_by_name=True)


class All(_Frozen):
    """Every condition holds."""

    all: tuple[Condition, ...] = Field(min_length=1)


class Any_(_Frozen):
    """At least one condition holds."""

    any: tuple[Condition, ...] = Field(min_length=1)


Condition = Annotated[str, Field(min_length=1)] | All | Any_
All.model_rebuild()
Any_.model_rebuild()


def _speed_atom(op: str, right: str, spec: GuardSpec, loc: tuple[str | int, ...]) -> tuple:
    try:
        value = float(right)
    except ValueError:
        raise LocatedValueError(f"speed is compared to a number, got {right!r}", loc) from None
    cuts = spec.speed_cuts
    if value not in cuts or op not in (">", "<="):
        raise LocatedValueError(
            f"'speed {op} {right}': use '>' or '<=' with a speed cut point "
            f"({', '.join(f'{c:g}' for c in cuts)}; declare more in vehicle.speed_cuts)",
            loc,
        )
    # zone j is cut[j-1] < speed <= cut[j]: 'speed > cut[i]' is zone >= i + 1
    return ("speed>" if op == ">" else "speed<=", 0, cuts.index(value) + 1)


def _parse_atom(text: str, spec: GuardSpec, loc: tuple[str | int, ...]) -> tuple:
    match = _ATOM.match(text)
    if not match:
        raise LocatedValueError(
            f"cannot read condition {text!r}: write 'SIGNAL >= BAND', 'SIGNAL < BAND', "
            "'speed > M/S' or 'speed <= M/S'",
            loc,
        )
    left, op, right = match.groups()
    if left == "speed":
        return _speed_atom(op, right, spec, loc)
    if left not in spec.signals:
        raise LocatedValueError(
            f"unknown signal {left!r}; declared: {', '.join(spec.signals)}", loc
        )
    zones = spec.signals[left].zones
    if op not in (">=", "<") or right not in zones:
        raise LocatedValueError(
            f"'{left} {op} {right}': a signal condition is 'SIGNAL >= BAND' or "
            f"'SIGNAL < BAND' with a band of {left} ({', '.join(zones)})",
            loc,
        )
    kind = "band" if op == ">=" else "below"
    return (kind, spec.signal_names.index(left), zones.index(right))


def compile_condition(cond: Condition, spec: GuardSpec, loc: tuple[str | int, ...]) -> Any:
    """The condition as nested tuples (see the module docstring); raises a located error."""
    if isinstance(cond, str):
        return _parse_atom(cond, spec, loc)
    if isinstance(cond, All):
        return (
            "all",
            *(compile_condition(c, spec, (*loc, "all", i)) for i, c in enumerate(cond.all)),
        )
    return ("any", *(compile_condition(c, spec, (*loc, "any", i)) for i, c in enumerate(cond.any)))


def holds(cond: Any, bands: tuple[int, ...], speed: int) -> bool:
    """Evaluate a compiled condition on signal bands and a speed zone.

    >>> holds(("any", ("band", 0, 2), ("speed>", 0, 2)), (1,), 2)
    True
    >>> holds(("below", 0, 2), (2,), 0)
    False
    """
    kind = cond[0]
    if kind == "band":
        return bands[cond[1]] >= cond[2]
    if kind == "below":
        return bands[cond[1]] < cond[2]
    if kind == "speed>":
        return speed >= cond[2]
    if kind == "speed<=":
        return speed < cond[2]
    if kind == "all":
        return all(holds(c, bands, speed) for c in cond[1:])
    return any(holds(c, bands, speed) for c in cond[1:])
