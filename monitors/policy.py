"""The one calibration policy of a monitor: which nominal series fits the filter, and which
series and false-alarm rate fit the Gamma that resolves the spec's FAR bands.

The filter is fitted on the nominal calibration errors (by default the detector's
``val_errors_``: the out-of-fold errors of every training frame with ``val_split="crossfit"``,
else its held-out validation errors), in recording order. The Gamma of the FAR bands is then
fitted on that series *after the filter* (``filter_series``: the score the bands are compared
with) at the detector's ``config.far``; for ``filter="none"`` the filtered series is the raw
series, so the bands' calibration is the detector's own. ``Monitor.from_detector``,
``Monitor.recalibrate``, ``Monitor(detector, spec, filter)`` without a calibration, the
``deepguard monitor train|calibrate`` commands and the campaign all go through
:func:`calibrate_scores`, so one detector and one nominal series give one θ whatever the entry
point.

>>> import numpy as np
>>> noise = np.random.default_rng(0).gamma(4.0, 0.01, 404)
>>> errors = np.convolve(noise, np.ones(5) / 5, "valid")  # a slowly varying error series
>>> flt = fit_score_filter("ar", errors, horizon=2)
>>> cal = calibrate_scores(flt, errors, far=0.05)
>>> cal == calibrate(filter_series(flt, errors), far=0.05)
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Literal, NamedTuple

import numpy as np

from deepguard.specs import CalibrationError

from .calibration import GammaCalibration, calibrate
from .filters import ARFilter, Mode, ScoreFilter, filter_series, make_filter

if TYPE_CHECKING:  # pragma: no cover
    from .detectors import Detector

__all__ = [
    "FilterKind",
    "MonitorCalibration",
    "calibrate_monitor",
    "calibrate_scores",
    "fit_score_filter",
]

FilterKind = Literal["ar", "window_max", "none"]


class MonitorCalibration(NamedTuple):
    """What :func:`calibrate_monitor` decides: the filter and the Gamma of the FAR bands."""

    filter: ScoreFilter
    calibration: GammaCalibration


def fit_score_filter(
    kind: FilterKind,
    errors: Sequence[float] | np.ndarray | None,
    *,
    horizon: int = 1,
    mode: Mode = "max",
    maxlag: int = 10,
    window: int = 5,
) -> ScoreFilter:
    """The score filter of a monitor; ``"ar"`` is fitted on the nominal ``errors``."""
    if kind == "ar":
        if errors is None:
            raise CalibrationError("no nominal errors to fit the AR filter on")
        return ARFilter.fit(errors, maxlag=maxlag, horizon=horizon, mode=mode)
    return make_filter(kind, window=window)


def calibrate_scores(
    flt: ScoreFilter, errors: Sequence[float] | np.ndarray, far: float
) -> GammaCalibration:
    """The Gamma of the FAR bands: fitted at ``far`` on the nominal ``errors`` as filtered by
    ``flt`` (from a fresh state; ``flt`` is left reset)."""
    return calibrate(filter_series(flt, errors), far=far)


def calibrate_monitor(
    detector: Detector,
    errors: Sequence[float] | np.ndarray | None = None,
    *,
    filter: FilterKind = "ar",
    horizon: int = 1,
    mode: Mode = "max",
    maxlag: int = 10,
    window: int = 5,
) -> MonitorCalibration:
    """The policy (module doc): filter fitted on ``errors`` (default the detector's
    ``val_errors_``), Gamma on the filtered series at ``detector.config.far``.

    Raises ``CalibrationError`` when there are no nominal errors or they cannot be calibrated.
    """
    series = errors if errors is not None else detector.val_errors_
    if series is None:
        raise CalibrationError(
            "no nominal errors to calibrate on: fit the detector, or pass errors= "
            "(e.g. detector.decision_function(nominal_frames))"
        )
    flt = fit_score_filter(filter, series, horizon=horizon, mode=mode, maxlag=maxlag, window=window)
    return MonitorCalibration(flt, calibrate_scores(flt, series, detector.config.far))
