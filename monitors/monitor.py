"""The ``Monitor`` pipeline: preprocessing → detector → score filter → verdict bands.

``step(frame)`` returns a :class:`~deepguard.specs.Verdict` for one frame and never raises: a
frame it cannot score (wrong shape or dtype, NaN, an exception inside) gives
``Verdict.faulted(reason)``, which the enforcer maps to the spec's fail-safe band.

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

import hashlib
import json
import math
import os
from collections import deque
from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, ValidationError

from deepguard.specs import Bands, CalibrationError, ResolvedBands, Spec, Verdict

from .calibration import GammaCalibration, calibrate
from .detectors import Detector, DetectorMeta
from .errors import ArtifactError, DetectorError
from .filters import (
    ARFilter,
    FilterMeta,
    NoFilter,
    ScoreFilter,
    filter_from_meta,
    filter_series,
    make_filter,
)

__all__ = ["METADATA_FILE", "WEIGHTS_FILE", "BatchScores", "Monitor", "MonitorMeta"]

METADATA_FILE = "monitor.json"
WEIGHTS_FILE = "weights.pt"
FORMAT = "deepguard-monitor"
FORMAT_VERSION = 1


class MonitorMeta(BaseModel):
    """The JSON metadata saved next to the weights."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["deepguard-monitor"] = FORMAT
    format_version: int = FORMAT_VERSION
    detector: DetectorMeta
    filter: FilterMeta
    bands: ResolvedBands
    spec_bands: Bands | None = None
    calibration: GammaCalibration | None = None
    weights_file: str = WEIGHTS_FILE
    weights_sha256: str
    torch_version: str


class BatchScores(NamedTuple):
    """Offline scores of a frame sequence (``score_batch``)."""

    errors: np.ndarray
    scores: np.ndarray
    bands: np.ndarray


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class Monitor:
    """Preprocessing + detector + filter + bands, stepped frame by frame.

    ``bands`` may be resolved cut points, or a spec / its ``Bands`` (``scale: far`` bands are
    resolved with ``calibration``, by default the detector's ``calibration_``).
    """

    def __init__(
        self,
        detector: Detector,
        bands: ResolvedBands | Bands | Spec,
        filter: ScoreFilter | None = None,
        *,
        calibration: GammaCalibration | None = None,
    ) -> None:
        if detector.net_ is None:
            raise DetectorError("a Monitor needs a fitted detector")
        self.detector = detector
        self.filter: ScoreFilter = filter if filter is not None else NoFilter()
        if isinstance(bands, Spec):
            bands = bands.bands
        self.spec_bands: Bands | None = bands if isinstance(bands, Bands) else None
        cal = calibration if calibration is not None else detector.calibration_
        #: The calibration the FAR bands were resolved with (saved in the metadata).
        self.calibration: GammaCalibration | None = cal
        if isinstance(bands, Bands):
            bands = bands.resolve(cal.threshold if cal is not None else None)
        self.bands: ResolvedBands = bands
        pre = detector.preprocessing
        self._shape = tuple(pre.input_shape)
        self._pre = pre
        self._buf: deque[torch.Tensor] = deque(maxlen=detector.window)

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_detector(
        cls,
        detector: Detector,
        spec: Spec | Bands | ResolvedBands,
        *,
        filter: Literal["ar", "window_max", "none"] = "ar",
        errors: np.ndarray | None = None,
        horizon: int = 1,
        mode: Literal["forecast", "max"] = "max",
        maxlag: int = 10,
        window: int = 5,
    ) -> Monitor:
        """A monitor whose filter is fitted on nominal ``errors`` (default: the detector's
        validation errors, in recording order)."""
        series = errors if errors is not None else detector.val_errors_
        if filter == "ar":
            if series is None:
                raise CalibrationError("no nominal errors to fit the AR filter on")
            flt: ScoreFilter = ARFilter.fit(series, maxlag=maxlag, horizon=horizon, mode=mode)
        else:
            flt = make_filter(filter, window=window)
        cal = calibrate(series, far=detector.config.far) if errors is not None else None
        return cls(detector, spec, flt, calibration=cal)

    # ------------------------------------------------------------------ online
    def reset(self) -> None:
        """Start a new run: forget the filter history and the frame window."""
        self.filter.reset()
        self._buf.clear()

    def _check(self, frame: object) -> np.ndarray | str:
        if not isinstance(frame, np.ndarray):
            return f"frame is a {type(frame).__name__}, not a numpy array"
        if frame.shape != self._shape:
            return f"frame shape {frame.shape} != expected {self._shape}"
        if frame.dtype != np.uint8:
            if frame.dtype.kind != "f":
                return f"frame dtype {frame.dtype} is not uint8 or float"
            if not np.isfinite(frame).all():
                return "frame has NaN or infinite pixels"
            if frame.min() < 0 or frame.max() > 255:
                return "float frame pixels outside [0, 255]"
            frame = frame.astype(np.float32)
        return np.ascontiguousarray(frame)

    def step(self, frame: np.ndarray) -> Verdict:
        """Score one ``(H, W, C)`` frame; never raises (faults become fault verdicts)."""
        try:
            checked = self._check(frame)
            if isinstance(checked, str):
                return Verdict.faulted(checked)
            x = self._pre.apply(checked[None])
            det = self.detector
            if det.window > 1:
                self._buf.append(x.reshape(-1))
                items = list(self._buf)
                items = [items[0]] * (det.window - len(items)) + items
                error = det.error_window(torch.stack(items))
            else:
                error = det.error_window(x)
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
    def score_batch(self, frames: np.ndarray) -> BatchScores:
        """Score a time-ordered sequence in one batch: the same numbers as ``reset()`` followed
        by ``step`` over the frames (raises ``DetectorError`` on malformed frames)."""
        errors = self.detector.decision_function(frames)
        self.reset()
        scores = filter_series(self.filter, errors)
        bands = np.array([self.bands.zone_of(s) for s in scores], dtype=np.int64)
        return BatchScores(errors=errors, scores=scores, bands=bands)

    def recalibrate(
        self, frames: np.ndarray, *, far: float | None = None, refit_filter: bool = True
    ) -> GammaCalibration:
        """Re-fit the Gamma calibration (and an AR filter) on nominal ``frames``; re-resolve
        FAR-based bands. Returns the new calibration."""
        errors = self.detector.decision_function(frames)
        det = self.detector
        if far is not None:
            try:
                det.config = type(det.config).model_validate(
                    {**det.config.model_dump(), "far": far}
                )
            except ValidationError as exc:
                raise CalibrationError(f"bad false-alarm rate {far!r}: {exc}") from None
        cal = calibrate(errors, far=det.config.far)
        det.calibration_, det.threshold_ = cal, cal.threshold(det.config.far)
        det.val_errors_ = errors
        self.calibration = cal
        if refit_filter and isinstance(self.filter, ARFilter):
            old = self.filter
            self.filter = ARFilter.fit(
                errors,
                maxlag=max(old.order, int(old.info.get("maxlag", 10)) or 10),
                horizon=old.horizon,
                mode=old.mode,
            )
        if self.spec_bands is not None:
            self.bands = self.spec_bands.resolve(cal.threshold)
        self.reset()
        return cal

    # ------------------------------------------------------------------ persistence
    @property
    def meta(self) -> MonitorMeta:
        """Metadata without the weights hash (filled in by :meth:`save`)."""
        return MonitorMeta(
            detector=self.detector.meta,
            filter=self.filter.meta(),
            bands=self.bands,
            spec_bands=self.spec_bands,
            calibration=self.calibration,
            weights_sha256="",
            torch_version=torch.__version__,
        )

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``weights.pt`` (state_dict) and ``monitor.json`` (metadata + sha256)."""
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        weights = out / WEIGHTS_FILE
        torch.save(self.detector._net().state_dict(), weights)
        meta = self.meta.model_copy(update={"weights_sha256": _sha256(weights)})
        (out / METADATA_FILE).write_text(meta.model_dump_json(indent=2) + "\n")
        return out

    @classmethod
    def load(cls, directory: str | os.PathLike[str]) -> Monitor:
        """Load a saved monitor; refuses a corrupted or mismatched one with ``ArtifactError``.

        >>> Monitor.load("/nonexistent")  # doctest: +IGNORE_EXCEPTION_DETAIL
        Traceback (most recent call last):
        ...
        deepguard.monitors.errors.ArtifactError: no monitor.json in /nonexistent
        """
        src = Path(directory)
        meta_path = src / METADATA_FILE
        if not meta_path.is_file():
            raise ArtifactError(f"no {METADATA_FILE} in {src}")
        try:
            raw = json.loads(meta_path.read_text())
            meta = MonitorMeta.model_validate(raw)
        except (json.JSONDecodeError, ValidationError, UnicodeDecodeError) as exc:
            raise ArtifactError(f"{meta_path}: invalid monitor metadata: {exc}") from None
        weights = src / meta.weights_file
        if not weights.is_file():
            raise ArtifactError(f"{meta_path} names {meta.weights_file}, which is missing")
        digest = _sha256(weights)
        if digest != meta.weights_sha256:
            raise ArtifactError(
                f"{weights}: sha256 {digest[:16]}… does not match the metadata "
                f"({meta.weights_sha256[:16]}…): the weights are corrupted or from another monitor"
            )
        try:
            state = torch.load(weights, map_location="cpu", weights_only=True)
        except Exception as exc:  # noqa: BLE001
            raise ArtifactError(f"{weights}: cannot load weights: {exc}") from None
        try:
            det = Detector.from_meta(meta.detector, state)
        except (RuntimeError, KeyError, TypeError, ValueError) as exc:
            raise ArtifactError(f"{weights} does not fit the metadata's detector: {exc}") from None
        mon = cls(det, meta.bands, filter_from_meta(meta.filter), calibration=meta.calibration)
        mon.spec_bands = meta.spec_bands
        return mon

    def __repr__(self) -> str:
        return (
            f"<Monitor {self.detector.name} filter={self.filter.meta().kind} "
            f"cuts={tuple(round(c, 6) for c in self.bands.cuts)}>"
        )
