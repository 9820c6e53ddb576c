"""One call that calibrates every signal of a guard spec: what the enforcer needs to step raw
scores (:func:`calibrate_guard`).

A spec's ``scale: far`` cut points are false-alarm rates; the enforcer compares raw scores, so
each such signal needs its cuts resolved on the signal's own nominal scores (the zero-inflated
Gamma of :func:`~deepguard.monitors.calibrate_signal`, the rule every signal monitor uses).
``scale: error`` cuts are scores already and resolve themselves. :func:`calibrate_guard` takes
every signal's nominal scores (the scores the enforcer will be given, e.g. the camera
monitor's filtered ``score_batch(frames).scores`` on nominal drives, a vehicle signal's
per-step values) and returns a :class:`GuardCalibration`, whose ``bands`` go to
``Enforcer(automaton, bands=...)``.

>>> import numpy as np
>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path("deepguard-aware"))
>>> rng = np.random.default_rng(0)
>>> nominal = {"novelty": rng.gamma(9.0, 0.002, 3000), "cte": rng.gamma(2.0, 0.3, 3000)}
>>> calibration = calibrate_guard(spec, nominal)
>>> [round(c, 2) for c in calibration.bands["cte"].cuts]
[1.99, 2.4, 2.76]
>>> enforcer = Enforcer(compile_spec(spec), bands=calibration.bands)
>>> enforcer.step({"novelty": 0.01, "cte": 0.4}, (0.0, 0.5, 0.0), 10.0).fault
False
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel, ConfigDict

from deepguard.specs import CalibrationError, GuardSpec, ResolvedBands

from .signal_calibration import SignalCalibration, calibrate_bands

__all__ = ["GuardCalibration", "calibrate_guard"]


class GuardCalibration(BaseModel):
    """Every signal's resolved cut points (``bands``: what the enforcer takes) and, for each
    signal given nominal scores, what its calibration learnt (``signals``: the Gamma fit, the
    summary and the empirical false-alarm rate of each resolved cut on those scores)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    spec: str
    bands: dict[str, ResolvedBands]
    signals: dict[str, SignalCalibration]


def calibrate_guard(spec: GuardSpec, nominal: Mapping[str, Any]) -> GuardCalibration:
    """Resolve every signal of ``spec`` from its nominal scores (module doc).

    ``nominal`` maps signal names to nominal scores (one array, or one array per run: finite,
    ≥ 0). A ``scale: far`` signal needs its scores; a ``scale: error`` one resolves itself and
    its scores, when given, only give the summary and the empirical false-alarm rates. Raises
    :class:`~deepguard.specs.CalibrationError` naming the signal: a far-scale signal without
    scores, scores for a signal the spec does not read, or any refusal of the calibration.
    """
    unknown = sorted(set(nominal) - set(spec.signals))
    if unknown:
        raise CalibrationError(
            f"nominal scores for {', '.join(map(repr, unknown))}, which {spec.name!r} does not "
            f"read (its signals: {', '.join(spec.signals)})"
        )
    bands: dict[str, ResolvedBands] = {}
    learnt: dict[str, SignalCalibration] = {}
    for name, signal in spec.signals.items():
        if name not in nominal:
            if signal.scale == "far":
                raise CalibrationError(
                    f"signal {name!r} has cut points on the false-alarm scale: give its "
                    f"nominal scores (calibrate_guard(spec, {{{name!r}: scores, ...}}))"
                )
            bands[name] = signal.resolve()
            continue
        try:
            bands[name], learnt[name] = calibrate_bands(nominal[name], signal)
        except CalibrationError as exc:
            raise CalibrationError(f"signal {name!r}: {exc}") from None
    return GuardCalibration(spec=spec.name, bands=bands, signals=learnt)
