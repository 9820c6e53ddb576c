"""DeepGuard monitors: autoencoder detectors, Gamma-calibrated thresholds, AR score filter.

Paper §III-A: per-frame reconstruction error (eq. 5), θ = F⁻¹(1 − FAR) of a Gamma fit of nominal
errors (eq. 6), an AR(m) forecast of the error series (eq. 7), stepped frame by frame into the
verdict bands of a guard spec.

Names are imported lazily (PEP 562), so ``import deepguard.monitors.cli`` does not load torch.

>>> from deepguard.monitors import DETECTORS
>>> DETECTORS
('sae', 'dae', 'denoising', 'vae', 'cae', 'lstm')
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS: dict[str, str] = {
    "BACKENDS": "backends",
    "BackendName": "backends",
    "make_scorer": "backends",
    "onnx_available": "backends",
    "MAX_EXTRAPOLATION": "calibration",
    "MAX_QUANTILE_RATIO": "calibration",
    "MIN_SAMPLES": "calibration",
    "GammaCalibration": "calibration",
    "calibrate": "calibration",
    "resolve_bands": "calibration",
    "UdacityLog": "data",
    "load_frames": "data",
    "load_image_folder": "data",
    "load_udacity": "data",
    "DETECTORS": "detectors",
    "Detector": "detectors",
    "DetectorConfig": "detectors",
    "DetectorMeta": "detectors",
    "DetectorName": "detectors",
    "ErrorStream": "detectors",
    "TrainingSummary": "detectors",
    "detector_class": "detectors",
    "make_detector": "detectors",
    "ArtifactError": "errors",
    "CalibrationError": "errors",
    "DataError": "errors",
    "DetectorError": "errors",
    "GammaFitWarning": "errors",
    "MonitorFault": "errors",
    "OutputError": "errors",
    "ARFilter": "filters",
    "FilterMeta": "filters",
    "NoFilter": "filters",
    "ScoreFilter": "filters",
    "WindowMax": "filters",
    "filter_series": "filters",
    "make_filter": "filters",
    "check_frame": "frames",
    "BatchScores": "monitor",
    "Monitor": "monitor",
    "FilterSettings": "monitor",
    "frame_signal": "monitor",
    "MonitorMeta": "artifact",
    "MonitorCalibration": "policy",
    "calibrate_monitor": "policy",
    "calibrate_scores": "policy",
    "fit_score_filter": "policy",
    "Preprocessing": "preprocess",
    "GuardCalibration": "guard_calibration",
    "calibrate_guard": "guard_calibration",
    "SignalCalibration": "signal_calibration",
    "calibrate_signal": "signal_calibration",
    "SignalError": "errors",
    "SignalInputError": "errors",
    "SignalMeta": "signals",
    "SignalMonitor": "signals",
    "SignalScores": "signals",
    "SignalStage": "signals",
    "TailFit": "tail",
    "fit_tail": "tail",
    "TailReport": "tail_report",
    "tail_report": "tail_report",
    "DeepEnsemble": "uncertainty",
    "MCDropout": "uncertainty",
    "CrossTrackError": "vehicle",
    "DriftRate": "vehicle",
    "HeadingError": "vehicle",
    "SteeringOscillation": "vehicle",
    "TimeToLineCrossing": "vehicle",
    "VehicleReading": "vehicle",
    "reading_from_state": "vehicle",
    "MapReading": "reference",
    "PurePursuit": "reference",
    "ReferenceDisagreement": "reference",
    "RiskFeatures": "risk",
    "RiskSignal": "risk",
    "RiskModel": "risk_model",
    "RiskTrainingConfig": "risk_model",
    "train_risk_model": "risk_model",
}

__all__ = [
    "BACKENDS",
    "DETECTORS",
    "MAX_EXTRAPOLATION",
    "MAX_QUANTILE_RATIO",
    "MIN_SAMPLES",
    "ARFilter",
    "ArtifactError",
    "BackendName",
    "BatchScores",
    "CalibrationError",
    "DataError",
    "Detector",
    "DetectorConfig",
    "DetectorError",
    "DetectorMeta",
    "DetectorName",
    "ErrorStream",
    "FilterMeta",
    "GammaCalibration",
    "GammaFitWarning",
    "GuardCalibration",
    "Monitor",
    "FilterSettings",
    "frame_signal",
    "MonitorCalibration",
    "MonitorFault",
    "OutputError",
    "MonitorMeta",
    "NoFilter",
    "Preprocessing",
    "ScoreFilter",
    "TrainingSummary",
    "UdacityLog",
    "WindowMax",
    "calibrate",
    "calibrate_guard",
    "calibrate_monitor",
    "calibrate_scores",
    "check_frame",
    "detector_class",
    "filter_series",
    "fit_score_filter",
    "load_frames",
    "load_image_folder",
    "load_udacity",
    "onnx_available",
    "make_detector",
    "make_filter",
    "make_scorer",
    "resolve_bands",
    "SignalCalibration",
    "calibrate_signal",
    "SignalError",
    "SignalInputError",
    "SignalMeta",
    "SignalMonitor",
    "SignalScores",
    "SignalStage",
    "TailFit",
    "TailReport",
    "fit_tail",
    "tail_report",
    "DeepEnsemble",
    "MCDropout",
    "CrossTrackError",
    "DriftRate",
    "HeadingError",
    "SteeringOscillation",
    "TimeToLineCrossing",
    "VehicleReading",
    "reading_from_state",
    "MapReading",
    "PurePursuit",
    "ReferenceDisagreement",
    "RiskFeatures",
    "RiskSignal",
    "RiskModel",
    "RiskTrainingConfig",
    "train_risk_model",
]

if TYPE_CHECKING:  # pragma: no cover
    from .artifact import MonitorMeta
    from .backends import BACKENDS, BackendName, make_scorer, onnx_available
    from .calibration import (
        MAX_EXTRAPOLATION,
        MAX_QUANTILE_RATIO,
        MIN_SAMPLES,
        GammaCalibration,
        calibrate,
        resolve_bands,
    )
    from .data import UdacityLog, load_frames, load_image_folder, load_udacity
    from .detectors import (
        DETECTORS,
        Detector,
        DetectorConfig,
        DetectorMeta,
        DetectorName,
        ErrorStream,
        TrainingSummary,
        detector_class,
        make_detector,
    )
    from .errors import (
        ArtifactError,
        CalibrationError,
        DataError,
        DetectorError,
        GammaFitWarning,
        MonitorFault,
        OutputError,
        SignalError,
        SignalInputError,
    )
    from .filters import (
        ARFilter,
        FilterMeta,
        NoFilter,
        ScoreFilter,
        WindowMax,
        filter_series,
        make_filter,
    )
    from .frames import check_frame
    from .guard_calibration import GuardCalibration, calibrate_guard
    from .monitor import BatchScores, Monitor
    from .policy import MonitorCalibration, calibrate_monitor, calibrate_scores, fit_score_filter
    from .preprocess import Preprocessing
    from .reference import MapReading, PurePursuit, ReferenceDisagreement
    from .risk import RiskFeatures, RiskSignal
    from .risk_model import RiskModel, RiskTrainingConfig, train_risk_model
    from .signal_calibration import SignalCalibration, calibrate_signal
    from .signals import (
        SignalMeta,
        SignalMonitor,
        SignalScores,
        SignalStage,
    )
    from .tail import TailFit, fit_tail
    from .tail_report import TailReport, tail_report
    from .uncertainty import DeepEnsemble, MCDropout
    from .vehicle import (
        CrossTrackError,
        DriftRate,
        HeadingError,
        SteeringOscillation,
        TimeToLineCrossing,
        VehicleReading,
        reading_from_state,
    )


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
