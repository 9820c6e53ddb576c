"""The detector base class: training, early stopping, cross-fitting, calibration and scoring.

An architecture is a subclass that sets ``name`` (one of :data:`DETECTORS`), ``default_hidden``
and, if it needs to, ``default_options``, and fills in the hooks:

- :meth:`Detector.build_network` (required): the torch module for the preprocessed input;
- :meth:`Detector.reconstruct`: the reconstruction of a batch (default ``net(x)``);
- :meth:`Detector.training_loss`: the loss of one mini-batch (default: the eq.-5 MSE);
- :meth:`Detector.training_ids` / :meth:`Detector.training_batch`: which frame indices are
  samples and how a mini-batch is cut from the training frames (default: single frames);
- :meth:`Detector.frame_errors` / :meth:`Detector.newest_error`: per-frame errors of a
  time-ordered sequence and the error of the newest frame of an online window (default: eq. 5
  on single frames).

Defining the subclass registers it; ``Detector(config, preprocessing)`` and
:meth:`Detector.from_meta` build the class registered for ``config.name``.

>>> det = Detector(DetectorConfig(name="cae"), Preprocessing())
>>> type(det).__name__, det.is_fitted
('ConvAutoencoder', False)
"""

from __future__ import annotations

import time
import warnings
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
import torch
from pydantic import ValidationError
from torch import nn

from deepguard.specs.errors import DeepGuardWarning

from ..calibration import GammaCalibration, calibrate
from ..errors import CalibrationError, DetectorError, one_line
from ..preprocess import Preprocessing
from .config import DetectorConfig, DetectorMeta, TrainingSummary
from .registry import DetectorName, detector_class, register
from .splits import check_groups, crossfit_folds, frames_sha256, n_distinct, validation_mask
from .training import out_of_fold_errors, train_network

if TYPE_CHECKING:  # pragma: no cover
    from .stream import ErrorStream

__all__ = ["Detector"]

#: Frames scored per forward pass by :meth:`Detector.errors_of`.
SCORING_CHUNK = 1024


class Detector:
    """A trainable autoencoder anomaly detector (see :mod:`deepguard.monitors.detectors`).

    Attributes after :meth:`fit`: ``net_`` (the torch module), ``threshold_`` (θ at
    ``config.far``), ``calibration_`` (:class:`GammaCalibration` of the validation errors),
    ``val_errors_`` (validation errors in recording order, for fitting an AR filter),
    ``training_`` (:class:`TrainingSummary`).
    """

    #: The registered detector name (set by each architecture).
    name: ClassVar[DetectorName]
    #: Layer widths / conv channels when ``config.hidden`` is empty.
    default_hidden: ClassVar[tuple[int, ...]] = ()
    #: Option defaults of this architecture that differ from :class:`DetectorConfig`'s.
    default_options: ClassVar[dict[str, Any]] = {}
    options_type: ClassVar[type[DetectorConfig]] = DetectorConfig

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" in cls.__dict__:
            register(cls)

    def __new__(cls, *args: Any, **kwargs: Any) -> Detector:
        """``Detector(config, preprocessing)`` builds the class registered for the name."""
        config = args[0] if args else kwargs.get("config")
        if cls is Detector and isinstance(getattr(config, "name", None), str):
            cls = detector_class(config.name)
        return super().__new__(cls)

    def __init__(self, config: DetectorConfig, preprocessing: Preprocessing) -> None:
        if config.name != self.name:
            raise DetectorError(f"{type(self).__name__} is {self.name!r}, not {config.name!r}")
        self.config = config
        self.preprocessing = preprocessing
        self.net_: nn.Module | None = None
        self.threshold_: float | None = None
        self.calibration_: GammaCalibration | None = None
        self.val_errors_: np.ndarray | None = None
        self.training_: TrainingSummary | None = None
        #: Show a tqdm bar during :meth:`fit` (unless ``fit(progress=...)`` says otherwise).
        self.progress = True

    # ------------------------------------------------------------------ architecture hooks
    @property
    def window(self) -> int:
        """Frames per sample: the newest frame and the ``window - 1`` before it."""
        return 1

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """A fresh network with layer widths ``hidden`` (called seeded by :meth:`build`)."""
        raise NotImplementedError

    def reconstruct(self, net: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """The reconstruction of a batch ``x`` (the shape of ``x``)."""
        return net(x)

    def training_loss(
        self, net: nn.Module, xb: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """The loss of mini-batch ``xb``; noise is drawn from ``generator`` only."""
        return ((net(xb) - xb) ** 2).mean()

    def training_ids(self, n_train: int) -> torch.Tensor:
        """Indices of the training frames a sample can end at."""
        return torch.arange(n_train)

    def training_batch(self, x: torch.Tensor, ids: torch.Tensor) -> torch.Tensor:
        """The mini-batch of the samples ending at ``ids``."""
        return x[ids]

    def frame_errors(self, net: nn.Module, x: torch.Tensor, start: int, stop: int) -> torch.Tensor:
        """Eq.-5 errors of frames ``start:stop`` of the time-ordered sequence ``x``."""
        xb = x[start:stop]
        return ((self.reconstruct(net, xb) - xb) ** 2).flatten(1).mean(1)

    def newest_error(self, net: nn.Module, window: torch.Tensor) -> float:
        """Eq.-5 error of the newest frame of an online input (``(1, C, H, W)`` here)."""
        return float(((self.reconstruct(net, window) - window) ** 2).mean())

    # ------------------------------------------------------------------ building
    def build(self) -> nn.Module:
        """A freshly initialised network for this config (seeded by ``config.seed``)."""
        hidden = self.config.hidden or self.default_hidden
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.config.seed)
            net = self.build_network(tuple(hidden))
        return net.eval()

    @property
    def is_fitted(self) -> bool:
        """Whether the detector has a network (trained, loaded or set)."""
        return self.net_ is not None

    @property
    def network(self) -> nn.Module:
        """The fitted network; ``DetectorError`` before :meth:`fit`."""
        if self.net_ is None:
            raise DetectorError(f"the {self.name} detector is not fitted: call fit(frames) first")
        return self.net_

    def state_dict(self) -> dict[str, torch.Tensor]:
        """The fitted network's weights (what :meth:`from_meta` loads)."""
        return self.network.state_dict()

    @property
    def meta(self) -> DetectorMeta:
        """Metadata (config, preprocessing, training summary, calibration)."""
        return DetectorMeta(
            config=self.config,
            preprocessing=self.preprocessing,
            training=self.training_,
            calibration=self.calibration_,
        )

    @classmethod
    def from_meta(cls, meta: DetectorMeta, state_dict: dict[str, torch.Tensor]) -> Detector:
        """Rebuild a trained detector of the class registered for ``meta.config.name``;
        raises ``RuntimeError`` if the weights do not fit."""
        det = detector_class(meta.config.name)(meta.config, meta.preprocessing)
        if not isinstance(det, cls):
            raise DetectorError(f"{meta.config.name!r} is a {type(det).__name__}, not {cls}")
        net = det.build()
        net.load_state_dict(state_dict, strict=True)
        det.net_ = net.eval()
        det.training_ = meta.training
        det.calibration_ = meta.calibration
        if meta.calibration is not None:
            det.threshold_ = meta.calibration.threshold(meta.config.far)
        return det

    # ------------------------------------------------------------------ scoring
    def preprocess(self, frames: np.ndarray, chunk: int = 2048) -> torch.Tensor:
        """Preprocess ``(N, H, W, C)`` frames into ``(N, C, H', W')`` float32 in chunks."""
        arr = np.asarray(frames)
        if arr.ndim == 3:
            arr = arr[None]
        shape = tuple(self.preprocessing.input_shape)
        if arr.ndim != 4 or tuple(arr.shape[1:]) != shape:
            raise DetectorError(f"expected frames of shape (N, {shape}), got {arr.shape}")
        parts = [self.preprocessing.apply(arr[i : i + chunk]) for i in range(0, len(arr), chunk)]
        if not parts:
            return torch.empty((0, *self.preprocessing.output_shape))
        return torch.cat(parts)

    def errors_of(self, net: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """Per-frame eq.-5 errors of preprocessed frames ``x`` under ``net``."""
        with torch.inference_mode():
            out = [
                self.frame_errors(net, x, s, min(s + SCORING_CHUNK, len(x)))
                for s in range(0, len(x), SCORING_CHUNK)
            ]
            return torch.cat(out) if out else torch.empty(0)

    def errors_tensor(self, x: torch.Tensor) -> torch.Tensor:
        """Per-frame eq.-5 errors of preprocessed frames ``x`` (a time-ordered sequence)."""
        return self.errors_of(self.network, x)

    def error_window(self, window: torch.Tensor) -> float:
        """Error of the newest frame given a ``(T, D)`` (lstm) or ``(1, C, H, W)`` input."""
        net = self.network
        with torch.inference_mode():
            return self.newest_error(net, window)

    def stream(self) -> ErrorStream:
        """An online scorer of this detector: one frame in, its error out (see
        :class:`~deepguard.monitors.ErrorStream`)."""
        from .stream import ErrorStream

        return ErrorStream(self)

    def decision_function(self, frames: np.ndarray) -> np.ndarray:
        """Per-frame reconstruction error (eq. 5), float64, higher = more anomalous.

        Frames are treated as one time-ordered sequence (this matters for ``lstm`` only).
        """
        return self.errors_tensor(self.preprocess(frames)).double().numpy()

    def predict(self, frames: np.ndarray) -> np.ndarray:
        """1 where the error exceeds ``threshold_`` (θ at ``config.far``), else 0."""
        if self.threshold_ is None:
            raise DetectorError("no threshold: fit on enough frames or set threshold_")
        return (self.decision_function(frames) > self.threshold_).astype(np.int64)

    # ------------------------------------------------------------------ calibration
    def calibrate(self, errors: np.ndarray, *, far: float | None = None) -> GammaCalibration:
        """Fit ``threshold_`` (Gamma θ at ``far``, default ``config.far``) on nominal
        ``errors``, kept as ``val_errors_``; a new ``far`` is stored in ``config``. Raises
        ``CalibrationError`` (and changes nothing) when the errors cannot be calibrated."""
        config = self.config
        if far is not None:
            try:
                config = self.options_type.model_validate({**config.model_dump(), "far": far})
            except ValidationError as exc:
                raise CalibrationError(f"bad false-alarm rate {far!r}: {one_line(exc)}") from None
        cal = calibrate(errors, far=config.far)
        threshold = cal.threshold(config.far)
        self.config, self.val_errors_ = config, errors
        self.calibration_, self.threshold_ = cal, threshold
        return cal

    def _calibrate_or_warn(self, errors: np.ndarray) -> None:
        """:meth:`calibrate` after training: a failure warns and leaves no ``threshold_``."""
        self.val_errors_ = errors
        try:
            self.calibrate(errors)
        except CalibrationError as exc:  # e.g. too few validation frames: no threshold_
            warnings.warn(
                f"{self.name}: no threshold calibrated: {exc}", DeepGuardWarning, stacklevel=4
            )
            self.calibration_, self.threshold_ = None, None

    # ------------------------------------------------------------------ training
    def fit(
        self,
        frames: np.ndarray,
        y: object = None,
        *,
        groups: Sequence[int] | np.ndarray | None = None,
        progress: bool | None = None,
    ) -> Detector:
        """Train on nominal frames (time-ordered ``(N, H, W, C)`` uint8); returns ``self``.

        Without ``groups`` the last ``val_fraction`` of the frames are held out for early
        stopping; their errors calibrate ``threshold_`` (Gamma at ``far``) and are kept in
        ``val_errors_``. With ``groups`` (e.g. a track id per frame) and ``config.val_split``:
        ``crossfit`` (default) calibrates on the out-of-fold errors of every frame over
        ``cv_folds`` folds of whole groups (see :meth:`_fit_crossfit`; costs ``cv_folds``
        extra trainings on part of the data), the calibration that transfers to unseen tracks;
        ``group_tail`` holds out the last ``val_fraction`` of every group; ``group`` holds out
        the last ``round(val_fraction × n_groups)`` whole groups; ``blocks`` (with or without
        groups) every k-th block of ``val_block`` frames.

        Why crossfit: the error level varies strongly between stretches of a track and between
        tracks, so a calibration set made of one stretch per track (``group_tail``) or of a few
        whole tracks (``group``) misplaces θ on a new track; the out-of-fold errors cover every
        stretch of every track, each scored by a model that never saw that track.
        """
        progress = self.progress if progress is None else progress
        arr = self._accept_frames(frames)
        start = time.perf_counter()
        if self.config.val_split == "crossfit" and groups is not None:
            g = check_groups(groups, len(arr))
            if n_distinct(g) >= 2:
                return self._fit_crossfit(arr, g, progress, start)
        is_val = validation_mask(self.config, len(arr), groups)
        if is_val is None:
            n_val = max(1, int(round(len(arr) * self.config.val_fraction)))
        else:  # validation frames last, each part in recording order
            arr, n_val = np.concatenate([arr[~is_val], arr[is_val]]), int(is_val.sum())
        return self._fit_holdout(arr, n_val, progress, start)

    def _accept_frames(self, frames: np.ndarray) -> np.ndarray:
        """``frames`` as an array; adopts their frame shape into ``preprocessing``."""
        arr = np.asarray(frames)
        if arr.ndim != 4:
            raise DetectorError(f"fit needs (N, H, W, C) frames, got shape {arr.shape}")
        if tuple(arr.shape[1:]) != tuple(self.preprocessing.input_shape):
            shape = tuple(int(s) for s in arr.shape[1:])
            try:
                self.preprocessing = Preprocessing.model_validate(
                    {**self.preprocessing.model_dump(), "input_shape": shape}
                )
            except ValidationError as exc:
                raise DetectorError(
                    f"frames of shape {shape} do not fit: {one_line(exc)}"
                ) from None
        return arr

    def _fit_holdout(self, arr: np.ndarray, n_val: int, progress: bool, start: float) -> Detector:
        """Train on all but the last ``n_val`` frames, early-stop and calibrate on those."""
        n = len(arr)
        n_train = n - n_val
        if n_train < max(2, self.window) or n_val < 1:
            raise DetectorError(f"too few frames to train and validate: {n}")
        x = self.preprocess(arr)
        x_val = x[n_train:]
        res = train_network(
            self, x[:n_train], x_val, self.config.epochs, progress=progress, desc=self.name
        )
        self.net_ = res.net
        self._calibrate_or_warn(self.errors_tensor(x_val).double().numpy())
        self.training_ = TrainingSummary(
            n_frames=n,
            n_train=n_train,
            n_val=n_val,
            epochs_run=len(res.train_losses),
            best_epoch=res.best_epoch,
            best_val_error=res.best_val_error,
            train_losses=tuple(res.train_losses),
            val_errors=tuple(res.val_errors),
            seconds=time.perf_counter() - start,
            frames_sha256=frames_sha256(arr),
            torch_version=torch.__version__,
        )
        return self

    def _fit_crossfit(
        self, arr: np.ndarray, g: np.ndarray, progress: bool, start: float
    ) -> Detector:
        """``val_split="crossfit"``: calibrate on out-of-fold errors of whole groups.

        Groups are dealt round-robin (in recording order) into ``k = min(cv_folds, n_groups)``
        folds. For each fold a model trained on the other folds early-stops on the fold and
        scores all of its frames; the Gamma is fitted to the pooled out-of-fold errors (every
        frame of every group, each scored by a model that never saw its group). The returned
        model is trained on all frames for the mean best epoch count of the fold models.

        Fold models get the final model's optimiser-step budget: ``epochs`` (and ``patience``)
        count passes over all ``n`` frames, i.e. ``epochs · n / n_fold`` passes over a fold's
        ``n_fold`` training frames, and a fold's best epoch converts back the same way. With a
        fixed epoch count a fold model (half the frames for two folds) would take half the
        steps; short of convergence its errors are then higher than the deployed model's and θ
        too high (measured: held-out FPR ≈ 0 at FAR 0.05 on testbed tracks).
        """
        n = len(arr)
        fold, k = crossfit_folds(g, self.config.cv_folds)
        x = self.preprocess(arr)
        oof, folds = out_of_fold_errors(self, x, fold, k, progress=progress)
        epochs = max(1, int(round(float(np.mean([r.best_passes for r in folds])))))
        res = train_network(self, x, None, epochs, progress=progress, desc=f"{self.name} all")
        self.net_ = res.net
        self._calibrate_or_warn(oof)
        m = min(len(r.val_curve) for r in folds)
        self.training_ = TrainingSummary(
            n_frames=n,
            n_train=n,
            n_val=n,
            epochs_run=len(res.train_losses),
            best_epoch=epochs,
            best_val_error=float(np.mean([r.best_val_error for r in folds])),
            train_losses=tuple(res.train_losses),
            val_errors=tuple(float(np.mean([r.val_curve[i] for r in folds])) for i in range(m)),
            seconds=time.perf_counter() - start,
            frames_sha256=frames_sha256(arr),
            torch_version=torch.__version__,
            cv_folds=k,
            fold_best_epochs=tuple(r.best_epoch for r in folds),
        )
        return self

    def __repr__(self) -> str:
        fitted = "fitted" if self.is_fitted else "unfitted"
        return f"<Detector {self.name} {fitted} input={self.preprocessing.output_shape}>"
