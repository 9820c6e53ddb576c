"""The calibration rule of a named signal (:class:`~deepguard.monitors.signals.SignalMonitor`'s
``fit_bands``): the autoencoders' Gamma (:func:`~deepguard.monitors.calibration.calibrate`, with
all its refusals) fitted on the positive nominal scores, zero-inflated for signals that are
often exactly 0 on nominal runs (:func:`calibrate_signal`). Opt-in, ``tail=`` fits another tail
model instead of the Gamma (:func:`~deepguard.monitors.tail.fit_tail`: peaks over threshold,
the empirical quantile, or ``"auto"``); the default is the Gamma, unchanged.

>>> as_scores([[0.1, 0.2], [0.3]]).tolist()
[0.1, 0.2, 0.3]
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, SerializerFunctionWrapHandler, model_serializer

from deepguard.specs import CalibrationError, ResolvedBands, Signal

from .calibration import GammaCalibration, calibrate
from .tail import TailFit, TailMethod, fit_tail

__all__ = ["SignalCalibration", "as_scores", "calibrate_bands", "calibrate_signal"]


class SignalCalibration(BaseModel):
    """What :func:`calibrate_signal` learnt from the nominal scores.

    ``gamma`` is the :func:`calibrate` fit of the ``n_positive`` scores above 0 (``None`` for
    ``scale: error`` cuts); ``empirical_far`` is the fraction of the nominal scores at or above
    each resolved cut point (the band a score equal to a cut belongs to). ``tail`` is the tail
    model the cuts come from and ``tail_fit`` its fit when ``calibrate_signal`` was given a
    ``tail`` other than ``"gamma"`` (``None`` otherwise: the Gamma; the two fields are then
    left out of the serialized model, which reads as before).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    scale: Literal["error", "far"]
    n: int
    n_positive: int
    score_mean: float
    score_max: float
    gamma: GammaCalibration | None = None
    empirical_far: tuple[float, ...] = ()
    tail: TailMethod = "gamma"
    tail_fit: TailFit | None = None

    @model_serializer(mode="wrap")
    def _drop_default_tail(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        data = handler(self)
        if self.tail_fit is None and self.tail == "gamma":
            data.pop("tail", None)
            data.pop("tail_fit", None)
        return data

    @property
    def positive_fraction(self) -> float:
        """Fraction of the nominal scores above 0."""
        return self.n_positive / self.n if self.n else 0.0

    def threshold(self, far: float) -> float:
        """θ with P(score ≥ θ) = ``far`` on the nominal runs: the tail (by default the Gamma) of
        the positive scores at ``far / positive_fraction`` (refused where ``far`` is not below
        that fraction)."""
        fit: TailFit | GammaCalibration | None = self.tail_fit or self.gamma
        if fit is None:
            raise CalibrationError("this signal was given absolute cuts: no false-alarm scale")
        q = self.positive_fraction
        if not 0.0 < far < q:
            raise CalibrationError(
                f"FAR {far:g} is not below the fraction of nominal steps where the signal is "
                f"above 0 ({q:.4g}): a cut at that rate would be 0; give absolute cuts "
                "(scale: error) or nominal runs where the signal varies"
            )
        return fit.threshold(far / q)


def as_scores(scores: Any) -> np.ndarray:
    """1-D float64 from an array-like of scores or a sequence of per-run score sequences."""
    try:
        return np.asarray(scores, dtype=np.float64).ravel()
    except (TypeError, ValueError):
        pass
    try:
        runs = [np.asarray(run, dtype=np.float64).ravel() for run in scores]
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"nominal scores must be numbers: {exc}") from None
    return np.concatenate(runs) if runs else np.zeros(0)


def calibrate_signal(
    scores: Any,
    far: Sequence[float] = (),
    *,
    scale: Literal["error", "far"] = "far",
    tail: Literal["gamma", "pot", "empirical", "auto"] = "gamma",
) -> SignalCalibration:
    """Calibrate a signal on its nominal ``scores`` (one array, or one array per run).

    Scores must be finite and ≥ 0. A signal is often exactly 0 on nominal runs (no outward
    drift, moving away from the lane edge, no sign change), which a Gamma with loc = 0 cannot
    fit, so the rule is zero-inflated: :func:`calibrate` (the autoencoders' Gamma, with all its
    refusals) is fitted on the positive scores only, at ``far / q`` where ``q`` is the fraction
    of positive scores, so P(score ≥ θ) = far on the nominal runs. With no zero this is exactly
    ``calibrate(scores, far)``. Refused with ``CalibrationError``: no positive score at all
    (e.g. a constant 0 drift on a straight road), a FAR not below ``q``, fewer than
    ``MIN_SAMPLES`` positive scores, or any refusal of :func:`calibrate`. ``scale="error"``
    fits nothing and only records the summary. ``tail`` other than ``"gamma"`` fits
    :func:`~deepguard.monitors.tail.fit_tail` of that method on the positive scores instead
    (its refusals replace the Gamma's; ``"auto"`` records the method it chose in ``tail``).

    >>> cal = calibrate_signal([0.0] * 100 + [0.1 + 0.01 * (i % 9) for i in range(100)], [0.1])
    >>> cal.positive_fraction, cal.threshold(0.1) == cal.gamma.threshold(0.2)
    (0.5, True)
    >>> x = [0.0] * 1000 + [float(v) for v in np.random.default_rng(0).lognormal(size=4000)]
    >>> pot = calibrate_signal(x, [0.01], tail="pot")
    >>> pot.tail, pot.threshold(0.01) == pot.tail_fit.threshold(0.0125)
    ('pot', True)
    """
    arr = as_scores(scores)
    if arr.size == 0:
        raise CalibrationError("no nominal scores to calibrate on")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise CalibrationError(
            f"{int(bad.sum())} of {arr.size} nominal scores are not finite (faulted steps? "
            "drop them: scores[~batch.faults])"
        )
    if (arr < 0).any():
        raise CalibrationError(f"{int((arr < 0).sum())} nominal scores are < 0: scores are ≥ 0")
    positive = arr[arr > 0]
    summary = {"n": int(arr.size), "n_positive": int(positive.size)}
    summary |= {"score_mean": float(arr.mean()), "score_max": float(arr.max())}
    if scale == "error":
        return SignalCalibration(scale="error", **summary)
    if positive.size == 0:
        raise CalibrationError(
            f"all {arr.size} nominal scores are 0 (a degenerate signal, e.g. no drift on a "
            "straight road): cut points on the false-alarm scale cannot be placed; give "
            "absolute cuts (scale: error) or nominal runs where the signal varies"
        )
    q = positive.size / arr.size
    for rate in far:
        if not 0.0 < rate < q:
            raise CalibrationError(
                f"FAR {rate:g}: the signal is above 0 on only {q:.4g} of the {arr.size} nominal "
                "steps, so no cut reaches that false-alarm rate; give absolute cuts (scale: "
                "error) or nominal runs where the signal varies"
            )
    if tail != "gamma":
        try:
            fit = fit_tail(positive, tail, far=[rate / q for rate in far] or 0.05)
        except CalibrationError as exc:
            raise CalibrationError(f"{positive.size} positive nominal scores: {exc}") from None
        return SignalCalibration(
            scale="far", gamma=fit.gamma, tail=fit.method, tail_fit=fit, **summary
        )
    try:
        gamma = calibrate(positive, far=[rate / q for rate in far] or 0.05)
    except CalibrationError as exc:
        raise CalibrationError(f"{positive.size} positive nominal scores: {exc}") from None
    return SignalCalibration(scale="far", gamma=gamma, **summary)


def calibrate_bands(scores: Any, signal: Signal) -> tuple[ResolvedBands, SignalCalibration]:
    """``signal``'s cut points resolved on its nominal ``scores`` by :func:`calibrate_signal`
    with the signal's ``tail`` (``scale: error`` cuts as given), and the calibration with the
    empirical false-alarm rate of each cut (the fraction of the scores at or above it).

    >>> from deepguard.specs import Signal
    >>> bands, cal = calibrate_bands([0.1 * (i % 10) for i in range(200)],
    ...                              Signal(scale="error", cuts={"B1": 0.5}))
    >>> bands.cuts, cal.empirical_far
    ((0.5,), (0.5,))
    """
    rates = tuple(signal.cuts.values()) if signal.scale == "far" else ()
    tail = signal.tail if signal.scale == "far" else "gamma"
    cal = calibrate_signal(scores, rates, scale=signal.scale, tail=tail)
    bands = signal.resolve(cal.threshold if signal.scale == "far" else None)
    arr = as_scores(scores)
    empirical = tuple(float(np.mean(arr >= cut)) for cut in bands.cuts)
    return bands, cal.model_copy(update={"empirical_far": empirical})
