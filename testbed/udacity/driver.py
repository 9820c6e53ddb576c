"""An ADS for the Udacity simulator: DAVE-2, Epoch or Chauffeur trained on a ``driving_log.csv``
recording, and the driver that steers the simulator's car with it.

The networks are the testbed's (:mod:`deepguard.testbed.networks`, input 3×84×96). A simulator
frame (320×160) is mapped onto that input as SelfOracle's preprocessing does, without its YUV
step: the sky (top 60 rows) and the car's bonnet (bottom 25 rows) are cropped, the remaining
75×320 is resized to 84×96 (box filter). :func:`network_frames` returns the result as the
testbed's 96×96 frame, whose bottom 12 rows (CarRacing's indicator bar, cut by
:func:`deepguard.testbed.models.preprocess`) are zero, so that training is
:func:`deepguard.testbed.models.train_ads` unchanged (augmentation, seeds, checkpoint) and
steering is :class:`deepguard.testbed.models.ADSDriver`'s.

The model outputs the steering; the throttle follows SelfOracle's and ThirdEye's ``drive.py``:
``1 - steering² - (speed / limit)²``, the limit dropping from ``max_speed`` to ``min_speed``
while the car is faster than it (downhill). A negative throttle is a brake, so the command O is
``(steer, max(t, 0), max(-t, 0))``.

>>> import numpy as np
>>> network_frames(np.zeros((2, 160, 320, 3), np.uint8)).shape
(2, 96, 96, 3)
>>> law = ThrottleLaw()
>>> law.command(0.0, speed=0.0), law.command(0.5, speed=15.0)
((0.0, 1.0, 0.0), (0.5, 0.5, 0.0))
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from ..errors import ArtifactMissing, TestbedError
from ..names import MODEL_NAMES
from ..sim import INDICATOR_ROWS
from .protocol import FRAME_SHAPE

__all__ = [
    "META_FILE",
    "NETWORK_HW",
    "ThrottleLaw",
    "UdacityADSMeta",
    "UdacityDriver",
    "network_frames",
    "train_udacity",
]

#: The metadata written next to the weights by :func:`train_udacity`.
META_FILE = "udacity-ads.json"
#: The networks' input (height, width) once the indicator rows are cut.
NETWORK_HW = (96 - INDICATOR_ROWS, 96)
#: SelfOracle's crop of a simulator frame: sky rows at the top, bonnet rows at the bottom.
DEFAULT_CROP = (60, 25)


def network_frames(frames: np.ndarray, crop: tuple[int, int] = DEFAULT_CROP) -> np.ndarray:
    """Simulator frames (N×H×W×3 or H×W×3, uint8) as the testbed's 96×96 network frames.

    >>> import numpy as np
    >>> out = network_frames(np.full((160, 320, 3), 200, np.uint8))
    >>> out.shape, int(out[:84].min()), int(out[84:].max())
    ((96, 96, 3), 200, 0)
    """
    from PIL import Image

    batch = np.asarray(frames)
    single = batch.ndim == 3
    if single:
        batch = batch[None]
    if batch.ndim != 4 or batch.shape[-1] != 3 or batch.dtype != np.uint8:
        raise TestbedError(f"frames must be (N, H, W, 3) uint8, got {batch.shape} {batch.dtype}")
    top, bottom = crop
    height = batch.shape[1]
    if top < 0 or bottom < 0 or height - top - bottom < 1:
        raise TestbedError(f"crop {crop} removes every row of a {height}-row frame")
    out = np.zeros((len(batch), 96, 96, 3), dtype=np.uint8)
    h, w = NETWORK_HW
    for i, frame in enumerate(batch):
        road = Image.fromarray(frame[top : height - bottom])
        out[i, :h] = np.asarray(road.resize((w, h), Image.Resampling.BOX), dtype=np.uint8)
    return out[0] if single else out


class ThrottleLaw(BaseModel):
    """SelfOracle's / ThirdEye's throttle: ``1 - steer² - (speed / limit)²`` (speed in the
    simulator's unit, mph), the limit ``min_speed`` while faster than the current limit."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    max_speed: float = Field(30.0, gt=0)
    min_speed: float = Field(10.0, gt=0)

    def command(
        self, steer: float, speed: float, limit: float | None = None
    ) -> tuple[float, float, float]:
        """O = (steer, throttle, brake) at ``speed`` under the speed ``limit`` in force."""
        limit = self.max_speed if limit is None else limit
        accel = 1.0 - steer * steer - (speed / limit) ** 2
        return float(steer), max(accel, 0.0), max(-accel, 0.0)

    def next_limit(self, speed: float, limit: float) -> float:
        """The limit for this frame given the previous one (the downhill hysteresis)."""
        return self.min_speed if speed > limit else self.max_speed


class UdacityADSMeta(BaseModel):
    """What :func:`train_udacity` wrote: the model, the frames it expects, its weights."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: str = "deepguard-udacity-ads"
    model: str
    frame_shape: tuple[int, int, int] = FRAME_SHAPE
    crop: tuple[int, int] = DEFAULT_CROP
    weights_file: str
    weights_sha256: str
    frames: int = 0
    stats: dict[str, float] = {}


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _training_data(log: Any, crop: tuple[int, int]) -> dict[str, np.ndarray]:
    """The ``train_ads`` dataset of a loaded recording (one track, frames in order)."""
    n = len(log.frames)
    return {
        "frames": network_frames(log.frames, crop),
        "steering": np.clip(log.steering, -1.0, 1.0).astype(np.float32),
        "track": np.zeros(n, dtype=np.int64),
        "step": np.arange(n, dtype=np.int64),
    }


def train_udacity(
    data: str | os.PathLike[str],
    out: str | os.PathLike[str],
    model: str = "dave2",
    config: Any = None,
    *,
    crop: tuple[int, int] = DEFAULT_CROP,
    progress: bool = True,
) -> tuple[Path, dict[str, float]]:
    """Train ``model`` by behavioural cloning on a Udacity recording (``driving_log.csv`` or
    its folder; centre camera and its steering); returns (metadata path, training stats).

    Writes ``<out>/ads-<model>.pt`` (:func:`~deepguard.testbed.models.train_ads`'s checkpoint)
    and ``<out>/udacity-ads.json`` (:class:`UdacityADSMeta`), which
    :meth:`UdacityDriver.load` and ``deepguard serve udacity --ads`` read. ``config`` is a
    :class:`~deepguard.testbed.models.TrainConfig`.
    """
    from deepguard.monitors import load_udacity

    from ..models import model_path, train_ads

    if model not in MODEL_NAMES:
        raise TestbedError(f"unknown ADS model {model!r}; known: {', '.join(MODEL_NAMES)}")
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    log = load_udacity(data)
    _, stats = train_ads(model, _training_data(log, crop), config, cache=folder, progress=progress)
    weights = model_path(model, folder)
    meta = UdacityADSMeta(
        model=model,
        frame_shape=tuple(int(v) for v in log.frames.shape[1:]),  # type: ignore[arg-type]
        crop=crop,
        weights_file=weights.name,
        weights_sha256=_sha256(weights),
        frames=len(log.frames),
        stats=stats,
    )
    path = folder / META_FILE
    path.write_text(meta.model_dump_json(indent=2) + "\n")
    return path, stats


def read_meta(path: str | os.PathLike[str]) -> tuple[UdacityADSMeta, Path]:
    """The metadata of a trained Udacity ADS (its folder or its ``udacity-ads.json``) and the
    folder; :class:`ArtifactMissing` / :class:`TestbedError` when it is missing or invalid."""
    where = Path(path)
    file = where / META_FILE if where.is_dir() else where
    if not file.is_file():
        raise ArtifactMissing(
            f"no {META_FILE} at {where}: train one with `deepguard train-udacity --data FOLDER "
            f"--out DIR`"
        )
    try:
        meta = UdacityADSMeta.model_validate(json.loads(file.read_text()))
    except (ValueError, ValidationError) as exc:
        raise TestbedError(f"{file}: not a Udacity ADS description ({str(exc)[:200]})") from None
    if meta.model not in MODEL_NAMES:
        raise TestbedError(f"{file}: unknown ADS model {meta.model!r}")
    return meta, file.parent


class UdacityDriver:
    """A Udacity-trained model as the simulator's driver: ``command(frame, speed)`` → O.

    ``frame`` is the simulator's camera (:attr:`frame_shape`, uint8 RGB), ``speed`` in the
    simulator's unit (mph). ``reset()`` starts a new run (Chauffeur's frame history, the
    throttle law's limit).

    >>> from deepguard.testbed.networks import build_model
    >>> drv = UdacityDriver(build_model("dave2"), UdacityADSMeta(
    ...     model="dave2", weights_file="-", weights_sha256="-"))
    >>> steer, throttle, brake = drv.command(np.zeros((160, 320, 3), np.uint8), speed=5.0)
    >>> -1.0 <= steer <= 1.0 and throttle >= 0.0 and brake == 0.0
    True
    """

    def __init__(
        self,
        model: Any,
        meta: UdacityADSMeta,
        throttle: ThrottleLaw | None = None,
        threads: int = 1,
    ) -> None:
        from ..models import ADSConfig, ADSDriver

        self.meta = meta
        self.name = meta.model
        self.frame_shape = tuple(meta.frame_shape)
        self.throttle = throttle or ThrottleLaw()
        self._steering = ADSDriver(model, meta.model, ADSConfig(threads=threads))
        self._limit = self.throttle.max_speed

    @classmethod
    def load(
        cls,
        path: str | os.PathLike[str],
        throttle: ThrottleLaw | None = None,
        threads: int = 1,
    ) -> UdacityDriver:
        """The driver :func:`train_udacity` saved in ``path``; refuses weights whose sha256
        differs from the metadata's."""
        from ..models import load_model

        meta, folder = read_meta(path)
        weights = folder / meta.weights_file
        if weights.name != f"ads-{meta.model}.pt" or not weights.is_file():
            raise ArtifactMissing(f"{folder}: the weights {meta.weights_file} are missing")
        if _sha256(weights) != meta.weights_sha256:
            raise TestbedError(f"{weights}: sha256 differs from {META_FILE} (corrupted or edited)")
        return cls(load_model(meta.model, folder), meta, throttle, threads)

    def reset(self) -> None:
        """Start a new run."""
        self._steering.reset()
        self._limit = self.throttle.max_speed

    def steer(self, frame: np.ndarray) -> float:
        """The model's steering in [-1, 1] for one simulator frame."""
        if frame.shape != self.frame_shape or frame.dtype != np.uint8:
            raise TestbedError(f"frame {frame.shape} {frame.dtype}: expected {self.frame_shape}")
        return self._steering.steer(network_frames(frame, tuple(self.meta.crop)))  # type: ignore[arg-type]

    def command(self, frame: np.ndarray, speed: float) -> tuple[float, float, float]:
        """O = (steer, throttle, brake) for ``frame`` at ``speed``."""
        steer = self.steer(frame)
        self._limit = self.throttle.next_limit(speed, self._limit)
        return self.throttle.command(steer, speed, self._limit)
