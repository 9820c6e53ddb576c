"""The ``Monitor`` pipeline: preprocessing → detector → score filter → verdict bands.

``step(frame)`` returns a :class:`~deepguard.specs.Verdict` for one frame and never raises: a
frame it cannot score (wrong shape or dtype, NaN, an exception inside) gives
``Verdict.faulted(reason)``, which the enforcer maps to the spec's fail-safe band.
``score_batch(frames)`` gives the same numbers for a whole sequence and flags the same frames.

Calibration policy (one for every entry point, see :mod:`deepguard.monitors.policy`): the score
filter is fitted on the nominal calibration errors, by default the detector's ``val_errors_``
(the out-of-fold errors of every training frame when the detector was fitted with groups and
``val_split="crossfit"``), and the Gamma that resolves the spec's FAR bands is fitted on that
series *after the filter*, at the detector's ``config.far``, so that θ(FAR) is the false-alarm
rate of the score the bands are actually compared with (for ``filter="none"`` the filtered
series is the raw one). :meth:`Monitor.from_detector`, :meth:`Monitor.recalibrate`, a
``Monitor`` built without an explicit ``calibration``, ``deepguard monitor train|calibrate`` and
the campaign apply it; the detector's own ``threshold_`` stays the raw-error θ of ``predict``.

>>> import numpy as np, torch
>>> _ = torch.set_num_threads(1)
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> from deepguard.monitors import make_detector
>>> frames = np.random.default_rng(0).integers(0, 255, (200, 24, 24, 3), dtype=np.uint8)
>>> det = make_detector("sae", crop=(0, 0, 0, 0), resize=(12, 12), epochs=2,
...                     val_fraction=0.3, progress=False).fit(frames)
>>> mon = Monitor.from_detector(det, load_spec(shipped_spec_path("deepguard-calibrated")))
>>> mon.step(frames[0]).fault, mon.step(np.zeros((5, 5))).fault
(False, True)
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import numpy as np
import torch

from deepguard.specs import (
    NOMINAL_ZONE,
    CalibrationError,
    GuardSpec,
    ResolvedBands,
    Signal,
    Verdict,
)

from .artifact import METADATA_FILE, WEIGHTS_FILE, MonitorMeta, load_artifact, save_artifact
from .backends import BackendName, make_scorer
from .calibration import GammaCalibration
from .detectors import Detector
from .errors import ArtifactError, DetectorError
from .filters import ARFilter, Mode, NoFilter, ScoreFilter, filter_from_meta
from .frames import check_frame, check_frames
from .policy import FilterKind, calibrate_monitor, calibrate_scores

__all__ = [
    "METADATA_FILE",
    "WEIGHTS_FILE",
    "BatchScores",
    "FilterSettings",
    "Monitor",
    "MonitorMeta",
]


class BatchScores(NamedTuple):
    """Offline scores of a frame sequence (``score_batch``), one entry per frame.

    A frame ``step`` would fault on has ``faults`` True, NaN error and score, band
    ``NOMINAL_ZONE`` (as :meth:`Verdict.faulted`) and its reason in ``reasons`` (``""`` else).
    """

    errors: np.ndarray
    scores: np.ndarray
    bands: np.ndarray
    faults: np.ndarray
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class FilterSettings:
    """How :meth:`Monitor.from_detector` fits a monitor's score filter
    (:func:`~deepguard.monitors.fit_score_filter`): its ``kind``; for ``"ar"`` the forecast
    ``horizon``, the ``mode`` and the largest lag ``maxlag`` of the fit; for ``"window_max"``
    its ``window``.

    >>> FilterSettings("ar", horizon=2)
    FilterSettings(kind='ar', horizon=2, mode='max', maxlag=10, window=5)
    """

    kind: FilterKind = "ar"
    horizon: int = 1
    mode: Mode = "max"
    maxlag: int = 10
    window: int = 5


#: The signal a camera monitor feeds (a v1 spec's one signal; the testbed's camera signal).
FRAME_SIGNAL = "novelty"


def frame_signal(spec: GuardSpec) -> Signal:
    """The signal of ``spec`` a frame monitor scores: ``novelty``, or the spec's only signal.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> frame_signal(load_spec(shipped_spec_path("deepguard-aware"))).scale
    'far'
    """
    if FRAME_SIGNAL in spec.signals:
        return spec.signals[FRAME_SIGNAL]
    if len(spec.signals) == 1:
        return next(iter(spec.signals.values()))
    raise CalibrationError(
        f"the spec reads {', '.join(spec.signals)}: name the frame monitor's signal "
        f"{FRAME_SIGNAL!r} or pass its Signal"
    )


class Monitor:
    """Preprocessing + detector + filter + bands, stepped frame by frame.

    ``bands`` may be resolved cut points, a spec :class:`~deepguard.specs.Signal`, or a spec
    (its ``novelty`` signal, or its only one: :func:`frame_signal`); ``scale: far`` cuts are
    resolved with ``calibration``, by default the policy's (module doc) on the detector's
    ``val_errors_`` (or the detector's ``calibration_`` when there is no filter).
    ``backend`` names who computes the errors (:mod:`deepguard.monitors.backends`: ``torch``,
    ``onnx``, ``onnx-int8``); the calibration and the cut points are the same for every one.
    """

    def __init__(
        self,
        detector: Detector,
        bands: ResolvedBands | Signal | GuardSpec,
        filter: ScoreFilter | None = None,
        *,
        calibration: GammaCalibration | None = None,
        backend: BackendName = "torch",
    ) -> None:
        if not detector.is_fitted:
            raise DetectorError("a Monitor needs a fitted detector")
        self.detector = detector
        self.filter: ScoreFilter = filter if filter is not None else NoFilter()
        if isinstance(bands, GuardSpec):
            bands = frame_signal(bands)
        self.spec_bands: Signal | None = bands if isinstance(bands, Signal) else None
        if calibration is None and isinstance(bands, Signal) and bands.scale == "far":
            calibration = self._policy_calibration()
        #: The calibration the FAR bands were resolved with (saved in the metadata).
        self.calibration: GammaCalibration | None = calibration
        if isinstance(bands, Signal):
            bands = bands.resolve(calibration.threshold if calibration is not None else None)
        self.bands: ResolvedBands = bands
        self._shape = tuple(detector.preprocessing.input_shape)
        self._scorer = make_scorer(detector, backend)

    @property
    def backend(self) -> str:
        """The scoring backend's name (``torch``, ``onnx`` or ``onnx-int8``)."""
        return self._scorer.name

    def use_backend(self, backend: BackendName, *, threads: int | None = None) -> Monitor:
        """Score with ``backend`` from now on (a new run starts); returns the monitor.
        ``threads``: ONNX Runtime's intra-op threads (default: torch's current number).

        >>> import numpy as np, torch
        >>> _ = torch.set_num_threads(1)
        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> from deepguard.monitors import make_detector, onnx_available
        >>> frames = np.random.default_rng(0).integers(0, 255, (200, 24, 24, 3), dtype=np.uint8)
        >>> det = make_detector("sae", crop=(0, 0, 0, 0), resize=(12, 12), epochs=2,
        ...                     val_fraction=0.3, progress=False).fit(frames)
        >>> mon = Monitor.from_detector(det, load_spec(shipped_spec_path("deepguard-calibrated")))
        >>> reference = mon.score_batch(frames[:50]).scores
        >>> if onnx_available():
        ...     fast = mon.use_backend("onnx").score_batch(frames[:50]).scores
        ...     assert np.allclose(fast, reference, rtol=1e-4)
        """
        self._scorer = make_scorer(self.detector, backend, threads=threads)
        self.reset()
        return self

    def _policy_calibration(self) -> GammaCalibration | None:
        det = self.detector
        if det.val_errors_ is not None:
            return calibrate_scores(self.filter, det.val_errors_, det.config.far)
        if isinstance(self.filter, NoFilter):  # the raw series is the filtered series
            return det.calibration_
        raise CalibrationError(
            "FAR bands need a calibration: the detector has no nominal errors to filter "
            "(pass calibration=, or use Monitor.from_detector(..., errors=...))"
        )

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_detector(
        cls,
        detector: Detector,
        spec: GuardSpec | Signal | ResolvedBands,
        *,
        filter: FilterKind | FilterSettings = "ar",
        errors: np.ndarray | None = None,
        horizon: int | None = None,
        mode: Mode | None = None,
        backend: BackendName = "torch",
    ) -> Monitor:
        """A monitor calibrated by the policy (module doc): the filter fitted on nominal
        ``errors`` (default: the detector's ``val_errors_``, in recording order), the FAR bands
        by the Gamma of the filtered series at ``detector.config.far``.

        ``filter`` is a filter kind, with the AR ``horizon`` and ``mode`` beside it (default 1
        and ``"max"``), or a :class:`FilterSettings` that holds them all (then without
        ``horizon`` and ``mode``). ``backend``: who scores (the class doc); the calibration is
        always of the detector's own float32 errors.

        >>> import numpy as np, torch
        >>> _ = torch.set_num_threads(1)
        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> from deepguard.monitors import make_detector
        >>> frames = np.random.default_rng(0).integers(0, 255, (200, 24, 24, 3), dtype=np.uint8)
        >>> det = make_detector("sae", crop=(0, 0, 0, 0), resize=(12, 12), epochs=2,
        ...                     val_fraction=0.3, progress=False).fit(frames)
        >>> spec = load_spec(shipped_spec_path("deepguard-calibrated"))
        >>> by_kind = Monitor.from_detector(det, spec, filter="ar", horizon=2)
        >>> by_settings = Monitor.from_detector(det, spec, filter=FilterSettings("ar", horizon=2))
        >>> by_kind.calibration == by_settings.calibration
        True
        """
        given = {k: v for k, v in (("horizon", horizon), ("mode", mode)) if v is not None}
        if isinstance(filter, FilterSettings):
            if given:
                raise TypeError("give horizon and mode inside the FilterSettings, not beside it")
            settings = filter
        else:
            settings = FilterSettings(filter, **given)
        flt, cal = calibrate_monitor(
            detector,
            errors,
            filter=settings.kind,
            horizon=settings.horizon,
            mode=settings.mode,
            maxlag=settings.maxlag,
            window=settings.window,
        )
        return cls(detector, spec, flt, calibration=cal, backend=backend)

    # ------------------------------------------------------------------ online
    def reset(self) -> None:
        """Start a new run: forget the filter history and the frame window."""
        self.filter.reset()
        self._scorer.reset()

    def step(self, frame: np.ndarray) -> Verdict:
        """Score one ``(H, W, C)`` frame; never raises (faults become fault verdicts)."""
        try:
            checked = check_frame(frame, self._shape)
            if isinstance(checked, str):
                return Verdict.faulted(checked)
            error = self._scorer.error(checked)
            if not math.isfinite(error):
                return Verdict.faulted(f"detector produced a non-finite error ({error})")
            score = float(self.filter.update(error))
            if not math.isfinite(score):
                return Verdict.faulted(f"filter produced a non-finite score ({score})")
            return Verdict(zone=self.bands.zone_of(score), score=score, error=error)
        except Exception as exc:  # noqa: BLE001 - the control loop must never see an exception
            return Verdict.faulted(f"monitor error: {type(exc).__name__}: {exc}")

    __call__ = step

    # ------------------------------------------------------------------ offline
    def score_batch(self, frames: Sequence[object] | np.ndarray) -> BatchScores:
        """Score a time-ordered sequence in one batch: the same numbers as ``reset()`` followed
        by ``step`` over the frames, and the same frames faulted; leaves the monitor reset.
        Raises ``DetectorError`` only if ``frames`` is not a sequence of frames."""
        checked = check_frames(frames, self._shape)
        n = len(checked.reasons)
        reasons = list(checked.reasons)
        errors, scores = np.full(n, math.nan), np.full(n, math.nan)
        bands = np.full(n, NOMINAL_ZONE, dtype=np.int64)
        raw = self._scorer.errors(checked.frames) if len(checked.index) else []
        self.reset()
        for i, error in zip(checked.index.tolist(), raw):
            error = float(error)
            if not math.isfinite(error):
                reasons[i] = f"detector produced a non-finite error ({error})"
                continue
            score = float(self.filter.update(error))
            if not math.isfinite(score):
                reasons[i] = f"filter produced a non-finite score ({score})"
                continue
            errors[i], scores[i], bands[i] = error, score, self.bands.zone_of(score)
        self.reset()
        faults = np.array([bool(r) for r in reasons], dtype=bool)
        return BatchScores(errors, scores, bands, faults, tuple(reasons))

    def errors(self, frames: Sequence[object] | np.ndarray) -> np.ndarray:
        """Raw eq.-5 errors (float64) of a time-ordered batch of frames, by the monitor's
        backend (before the filter); ``DetectorError`` naming the first frame it cannot score
        (a campaign's recorded frames are all scorable)."""
        checked = check_frames(frames, self._shape)
        bad = next((i for i, why in enumerate(checked.reasons) if why), None)
        if bad is not None:
            raise DetectorError(f"frame {bad} cannot be scored: {checked.reasons[bad]}")
        return self._scorer.errors(checked.frames) if len(checked.index) else np.empty(0)

    def recalibrate(
        self, frames: np.ndarray, *, far: float | None = None, refit_filter: bool = True
    ) -> GammaCalibration:
        """Re-calibrate on nominal ``frames`` by the policy (module doc): the detector's θ on
        their errors, an AR filter refitted on them (unless ``refit_filter=False``), and the
        FAR bands re-resolved by the Gamma of the filtered errors. Returns that Gamma."""
        det = self.detector
        errors = det.decision_function(frames)
        det.calibrate(errors, far=far)
        if refit_filter and isinstance(self.filter, ARFilter):
            old = self.filter
            self.filter = ARFilter.fit(
                errors,
                maxlag=max(old.order, int(old.info.get("maxlag", 10)) or 10),
                horizon=old.horizon,
                mode=old.mode,
            )
        cal = calibrate_scores(self.filter, errors, det.config.far)
        self.calibration = cal
        if self.spec_bands is not None:
            self.bands = self.spec_bands.resolve(cal.threshold)
        self.reset()
        return cal

    # ------------------------------------------------------------------ persistence
    @property
    def meta(self) -> MonitorMeta:
        """Metadata without the hashes (filled in by :meth:`save`)."""
        return MonitorMeta(
            detector=self.detector.meta,
            filter=self.filter.meta(),
            bands=self.bands,
            spec_bands=self.spec_bands,
            calibration=self.calibration,
            weights_sha256="",
            torch_version=torch.__version__,
            backend=self.backend,
        )

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``weights.pt`` (state_dict) and ``monitor.json`` (metadata + sha256 of the
        weights and of the metadata, see :mod:`deepguard.monitors.artifact`)."""
        return save_artifact(directory, self.meta, self.detector.state_dict())

    @classmethod
    def load(
        cls, directory: str | os.PathLike[str], *, backend: BackendName | None = None
    ) -> Monitor:
        """Load a saved monitor; refuses a corrupted, edited or mismatched one with
        ``ArtifactError``. ``backend``: who scores (default: the one it was saved with); an
        ONNX backend is exported from the checked float32 weights.

        >>> Monitor.load("/nonexistent")  # doctest: +IGNORE_EXCEPTION_DETAIL
        Traceback (most recent call last):
        ...
        deepguard.monitors.errors.ArtifactError: no monitor.json in /nonexistent
        """
        meta, state, weights = load_artifact(directory)
        try:
            det = Detector.from_meta(meta.detector, state)
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"{weights} does not fit the metadata's detector: {exc}") from None
        mon = cls(
            det,
            meta.bands,
            filter_from_meta(meta.filter),
            calibration=meta.calibration,
            backend=backend or meta.backend,
        )
        mon.spec_bands = meta.spec_bands
        return mon

    def __repr__(self) -> str:
        return (
            f"<Monitor {self.detector.name} filter={self.filter.meta().kind} "
            f"backend={self.backend} "
            f"cuts={tuple(round(c, 6) for c in self.bands.cuts)}>"
        )
