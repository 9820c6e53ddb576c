"""Verdict bands: the finite abstraction of a real-valued monitor score.

A spec declares ordered cut points (``B1 < B2 < B3``, optionally a warning cut inside B1). Once
resolved to absolute score values, the cut points split the real line into *zones*
``N < B1 [< B1+] < B2 < B3``; the enforcer automaton reads the zone index. The map from score to
zone is monotone, so anything proved over zones holds for every real-valued score trace.

>>> bands = ResolvedBands(cuts=(0.05, 0.055, 0.059, 0.069), zones=("N", "B1", "B1+", "B2", "B3"))
>>> [bands.zone_name(bands.zone_of(s)) for s in (0.01, 0.05, 0.056, 0.06, 0.5)]
['N', 'B1', 'B1+', 'B2', 'B3']
"""

from __future__ import annotations

import math
from bisect import bisect_right
from typing import NamedTuple

from pydantic import BaseModel, ConfigDict, model_validator

NOMINAL_ZONE = 0


class ResolvedBands(BaseModel):
    """Cut points in score units (strictly increasing) and the zone names they delimit.

    ``zones[0]`` is always ``"N"``; a score ``s`` lies in zone ``i`` where ``i`` is the number of
    cut points ``<= s`` (a score equal to a cut point belongs to the higher zone, as in the
    paper's Algorithm 2: ``e >= 0.05`` activates L1).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    cuts: tuple[float, ...]
    zones: tuple[str, ...]
    #: Where the cut points came from: ``"error"`` (absolute values in the spec) or ``"far"``
    #: (false-alarm rates resolved by a calibration).
    source: str = "error"

    @model_validator(mode="after")
    def _check(self) -> ResolvedBands:
        if len(self.zones) != len(self.cuts) + 1:
            raise ValueError("zones must have exactly one more entry than cuts")
        if self.zones[0] != "N":
            raise ValueError("the first zone must be 'N'")
        if any(not math.isfinite(c) for c in self.cuts):
            raise ValueError("cut points must be finite")
        if any(b <= a for a, b in zip(self.cuts, self.cuts[1:])):
            raise ValueError(f"cut points must be strictly increasing, got {self.cuts}")
        return self

    def zone_of(self, score: float) -> int:
        """Zone index of a finite score (0 = nominal); NaN is no score: callers map it to a fault.

        >>> ResolvedBands(cuts=(1.0, 2.0), zones=("N", "B1", "B2")).zone_of(1.0)
        1
        """
        return bisect_right(self.cuts, score)

    def zone_name(self, zone: int) -> str:
        """Name of zone index ``zone``."""
        return self.zones[zone]

    def zone_index(self, name: str) -> int:
        """Index of the zone called ``name`` (``KeyError``-free: raises ``ValueError``)."""
        try:
            return self.zones.index(name)
        except ValueError:
            raise ValueError(f"unknown band {name!r}; known: {', '.join(self.zones)}") from None


class Verdict(NamedTuple):
    """What a monitor says about one frame; the enforcer's input.

    ``zone`` is the index into the spec's zones (0 = nominal); the enforcer's ``Decision.band``
    is that zone's name (``"B2"``). On a fault the monitor sets ``fault=True`` and the scores to
    NaN; the enforcer then applies the spec's fail-safe band.

    >>> Verdict(zone=0, score=0.01, error=0.012).fault
    False
    """

    zone: int
    score: float
    error: float
    fault: bool = False
    reason: str = ""

    @classmethod
    def faulted(cls, reason: str) -> Verdict:
        """A verdict for a frame that could not be scored.

        >>> Verdict.faulted("NaN pixels").fault
        True
        """
        return cls(zone=NOMINAL_ZONE, score=math.nan, error=math.nan, fault=True, reason=reason)
