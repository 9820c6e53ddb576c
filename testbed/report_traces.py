"""The guarded run that a score-and-level plot shows: every signal the guard reads, with its
scores along the run, its own cut points (resolved, in score units) and band names, and the
guard's level names (:class:`GuardedTrace`, built from a run log by :func:`guarded_trace`).

>>> trace = GuardedTrace(scores=[0.0, 0.2], level=[0, 1], mode=["auto", "auto"], cuts=(0.1,))
>>> [(s.name, s.bands) for s in trace.panels], trace.level_labels
([('score', ('B1',))], ('NOMINAL', 'L1', 'L2', 'L3'))
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["GuardedTrace", "SignalTrace", "guarded_trace"]


@dataclass(frozen=True)
class SignalTrace:
    """One signal a guard reads, along one guarded run: its score per step (NaN where it
    faulted), its cut points in score units, the bands they open (``B1`` ...) and, for cut
    points given as false-alarm rates, the rate each was placed at.

    >>> SignalTrace("cte", (0.1, 2.0), (0.5, 1.0), ("B1", "B2"), far=(0.01, 0.001)).top
    2.0
    """

    name: str
    scores: tuple[float, ...]
    cuts: tuple[float, ...]
    bands: tuple[str, ...]
    far: tuple[float, ...] = ()
    role: str = "decisive"

    @property
    def top(self) -> float:
        """The highest finite score (NaN: none)."""
        finite = [s for s in self.scores if np.isfinite(s)]
        return max(finite) if finite else float("nan")

    @property
    def top_band(self) -> str:
        """The highest band the score reached (``N``: below every cut point).

        >>> SignalTrace("cte", (0.1, 0.7), (0.5, 1.0), ("B1", "B2")).top_band
        'B1'
        """
        top = self.top
        crossed = [b for c, b in zip(self.cuts, self.bands) if np.isfinite(top) and top >= c]
        return crossed[-1] if crossed else "N"


@dataclass(frozen=True)
class GuardedTrace:
    """One guarded run for the score-and-level plot: the first signal's score (``scores``,
    ``cuts``: the fields of a one-signal trace), the guard level and the driving mode per step;
    ``signals``: every signal the guard reads (empty: ``scores`` and ``cuts`` alone, with the
    paper's band names); ``level_names``: the guard's levels, least restrictive first (empty:
    ``L1``, ``L2``, ...); ``spec``, ``detector``, ``run``: what ran (for the title);
    ``misbehaviours``: the steps the car misbehaved at."""

    scores: list[float]
    level: list[int]
    mode: list[str]
    cuts: tuple[float, ...]
    signals: tuple[SignalTrace, ...] = ()
    level_names: tuple[str, ...] = ()
    spec: str = ""
    detector: str = ""
    run: str = ""
    misbehaviours: tuple[int, ...] = ()

    @property
    def panels(self) -> tuple[SignalTrace, ...]:
        """The signals to plot, one panel each."""
        if self.signals:
            return self.signals
        names = ("B1", "B1+", "B2", "B3") if len(self.cuts) == 4 else ("B1", "B2", "B3")
        bands = names[: len(self.cuts)] if len(self.cuts) <= len(names) else ()
        bands = bands or tuple(f"B{i + 1}" for i in range(len(self.cuts)))
        return (SignalTrace("score", tuple(self.scores), tuple(self.cuts), bands),)

    @property
    def level_labels(self) -> tuple[str, ...]:
        """The name of each level, ``NOMINAL`` (level 0) first."""
        if self.level_names:
            return ("NOMINAL", *self.level_names)
        top = max([*self.level, 3])
        return ("NOMINAL", *(f"L{i}" for i in range(1, top + 1)))


def _column(log: Mapping[str, Any], name: str, fallback: str | None = None) -> np.ndarray:
    key = name if name in log or fallback is None else fallback
    return np.asarray(log[key], dtype=np.float64)


def guarded_trace(
    log: Mapping[str, Any],
    spec: Any,
    bands: Mapping[str, Any],
    *,
    detector: str = "",
    run: str = "",
) -> GuardedTrace:
    """The :class:`GuardedTrace` of one guarded run log (its columns by name: ``score``,
    ``level``, ``mode``, ``misbehaviour`` and each signal's ``score_<name>``) of a guard of
    ``spec`` (a :class:`~deepguard.specs.GuardSpec`) whose signals were banded by ``bands``
    (signal name -> :class:`~deepguard.specs.ResolvedBands`, e.g. the enforcer's ``bands``).

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> from deepguard.specs.verdict import ResolvedBands
    >>> spec = load_spec(shipped_spec_path("deepguard-aware"))
    >>> bands = {"novelty": ResolvedBands(cuts=(0.01, 0.02), zones=("N", "B1", "B2")),
    ...          "cte": ResolvedBands(cuts=(0.5, 1.0, 1.5), zones=("N", "B1", "B2", "B3"))}
    >>> log = {"score": [0.0, 0.03], "level": [0, 2], "mode": ["auto", "auto"],
    ...        "misbehaviour": [0, 1], "score_novelty": [0.0, 0.03], "score_cte": [0.1, 1.2]}
    >>> trace = guarded_trace(log, spec, bands, detector="vae", run="fog@1, track 1000")
    >>> [(s.name, s.cuts, s.far) for s in trace.signals]
    [('novelty', (0.01, 0.02), (0.05, 0.01)), ('cte', (0.5, 1.0, 1.5), (0.01, 0.003, 0.001))]
    >>> trace.level_labels, trace.misbehaviours
    (('NOMINAL', 'caution', 'ease', 'slow', 'stop'), (1,))
    """
    signals = []
    for i, (name, declared) in enumerate(spec.signals.items()):
        resolved = bands.get(name)
        cuts = tuple(float(c) for c in resolved.cuts) if resolved is not None else ()
        scores = _column(log, f"score_{name}", "score" if i == 0 else None)
        signals.append(
            SignalTrace(
                name=name,
                scores=tuple(float(s) for s in scores),
                cuts=cuts,
                bands=tuple(declared.cuts),
                far=tuple(declared.cuts.values()) if declared.scale == "far" else (),
                role=declared.role,
            )
        )
    first = signals[0]
    misbehaviour = np.asarray(log.get("misbehaviour", ()), dtype=np.float64)
    return GuardedTrace(
        scores=np.nan_to_num(np.asarray(log["score"], float)).tolist(),
        level=np.asarray(log["level"], int).tolist(),
        mode=np.asarray(log["mode"]).astype(str).tolist(),
        cuts=first.cuts,
        signals=tuple(signals),
        level_names=tuple(lv.name for lv in spec.levels),
        spec=spec.name,
        detector=detector,
        run=run,
        misbehaviours=tuple(int(i) for i in np.flatnonzero(np.nan_to_num(misbehaviour) > 0)),
    )
