"""DeepGuard monitors: autoencoder detectors, Gamma-calibrated thresholds, AR score filter.

Paper §III-A: per-frame reconstruction error (eq. 5), θ = F⁻¹(1 − FAR) of a Gamma fit of nominal
errors (eq. 6), an AR(m) forecast of the error series (eq. 7), stepped frame by frame into the
verdict bands of a guard spec.

>>> from deepguard.monitors import DETECTORS
>>> DETECTORS
('sae', 'dae', 'denoising', 'vae', 'cae', 'lstm')
"""

from .calibration import MIN_SAMPLES, GammaCalibration, calibrate, resolve_bands
from .data import UdacityLog, load_frames, load_image_folder, load_udacity
from .detectors import (
    DETECTORS,
    Detector,
    DetectorConfig,
    DetectorMeta,
    TrainingSummary,
    make_detector,
)
from .errors import ArtifactError, CalibrationError, DataError, DetectorError, MonitorFault
from .filters import ARFilter, FilterMeta, NoFilter, ScoreFilter, WindowMax, make_filter
from .monitor import BatchScores, Monitor, MonitorMeta
from .preprocess import Preprocessing

__all__ = [
    "DETECTORS",
    "MIN_SAMPLES",
    "ARFilter",
    "ArtifactError",
    "BatchScores",
    "CalibrationError",
    "DataError",
    "Detector",
    "DetectorConfig",
    "DetectorError",
    "DetectorMeta",
    "FilterMeta",
    "GammaCalibration",
    "Monitor",
    "MonitorFault",
    "MonitorMeta",
    "NoFilter",
    "Preprocessing",
    "ScoreFilter",
    "TrainingSummary",
    "UdacityLog",
    "WindowMax",
    "calibrate",
    "load_frames",
    "load_image_folder",
    "load_udacity",
    "make_detector",
    "make_filter",
    "resolve_bands",
]
