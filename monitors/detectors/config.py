"""The detectors' frozen models: options (:class:`DetectorConfig`), the training summary and the
metadata saved next to the weights (:class:`DetectorMeta`, stored in ``monitor.json``).

>>> DetectorConfig(name="vae", latent=8).latent
8
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from ..calibration import GammaCalibration
from ..preprocess import Preprocessing
from .registry import DetectorName

__all__ = ["DetectorConfig", "DetectorMeta", "TrainingSummary", "ValSplit"]

ValSplit = Literal["crossfit", "group_tail", "group", "tail", "blocks"]


class DetectorConfig(BaseModel):
    """Architecture and training options (``hidden``: layer widths / conv channels)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: DetectorName
    hidden: tuple[int, ...] = ()
    latent: int = Field(default=16, ge=1)
    window: int = Field(default=1, ge=1)
    noise_std: float = Field(default=0.1, ge=0)
    beta: float = Field(default=1.0, ge=0)
    epochs: int = Field(default=30, ge=1)
    batch_size: int = Field(default=64, ge=1)
    lr: float = Field(default=1e-3, gt=0)
    weight_decay: float = Field(default=0.0, ge=0)
    val_fraction: float = Field(default=0.1, gt=0, lt=1)
    #: How ``fit(frames, groups=...)`` holds out validation frames: ``group_tail`` the last
    #: ``val_fraction`` of every group (e.g. track), ``group`` whole trailing groups, ``tail``
    #: the last ``val_fraction`` of the recording. Without groups all three mean ``tail``.
    #: ``blocks`` holds out every k-th block of ``val_block`` consecutive frames (k =
    #: round(1/val_fraction)), spreading validation over the whole recording. ``crossfit``
    #: (default) with groups: out-of-fold errors of every frame over ``cv_folds`` folds of whole
    #: groups (see :meth:`Detector.fit`); without groups it means ``tail``.
    val_split: ValSplit = "crossfit"
    #: Folds of whole groups for ``val_split="crossfit"`` (at most the number of groups).
    cv_folds: int = Field(default=2, ge=2)
    val_block: int = Field(default=50, ge=1)
    patience: int = Field(default=5, ge=1)
    seed: int = 0
    far: float = Field(default=0.05, gt=0, lt=1)


class TrainingSummary(BaseModel):
    """What a detector was trained on and how training went."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_frames: int
    n_train: int
    n_val: int
    epochs_run: int
    best_epoch: int
    best_val_error: float
    train_losses: tuple[float, ...]
    val_errors: tuple[float, ...]
    seconds: float
    frames_sha256: str
    torch_version: str
    #: ``crossfit`` only: folds used, and the best epoch of each fold's model (in passes over
    #: that fold's training frames).
    cv_folds: int = 0
    fold_best_epochs: tuple[int, ...] = ()


class DetectorMeta(BaseModel):
    """Everything needed to rebuild a trained detector around its ``state_dict``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    config: DetectorConfig
    preprocessing: Preprocessing
    training: TrainingSummary | None = None
    calibration: GammaCalibration | None = None
