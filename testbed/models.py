"""The ADS models DAVE-2, Epoch and Chauffeur: preprocessing, behavioural cloning, saved
weights, and the driver that steers with a trained model.

The networks are in :mod:`.networks` (:func:`build_model` is importable from here too). The
models output the steering only; throttle and brake come from a speed controller that slows
down with the steering magnitude (:func:`deepguard.testbed.control.steer_speed_target`).

>>> from deepguard.testbed.models import MODEL_NAMES
>>> MODEL_NAMES
('dave2', 'epoch', 'chauffeur')
"""

from __future__ import annotations

import os
import time
from collections import deque
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .control import speed_command, steer_speed_target
from .data import cache_dir, load_dataset
from .errors import ArtifactMissing, TestbedError
from .names import MODEL_NAMES, ModelName
from .networks import build_model
from .sim import INDICATOR_ROWS

__all__ = [
    "MODEL_NAMES",
    "SEQ_GAP",
    "SEQ_LEN",
    "ADSConfig",
    "ADSDriver",
    "ModelName",
    "TrainConfig",
    "build_model",
    "load_model",
    "model_path",
    "preprocess",
    "train_ads",
]
#: Chauffeur's sequence: this many frames, this many steps apart.
SEQ_LEN, SEQ_GAP = 4, 2


def preprocess(frames: np.ndarray) -> np.ndarray:
    """uint8 frames (…×96×96×3) → float32 (…×3×84×96) in [0, 1], indicator bar cropped.

    >>> preprocess(np.zeros((96, 96, 3), np.uint8)).shape
    (3, 84, 96)
    """
    x = frames[..., : 96 - INDICATOR_ROWS, :, :].astype(np.float32) / 255.0
    return np.moveaxis(x, -1, -3)


class TrainConfig(BaseModel):
    """Behavioural-cloning hyper-parameters (augmentation after the paper: flip, translate,
    brightness)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    epochs: int = Field(6, ge=1)
    batch_size: int = Field(64, ge=1)
    lr: float = Field(1e-3, gt=0)
    seed: int = 0
    max_shift: int = Field(4, ge=0, description="horizontal translation, pixels")
    shift_steer: float = Field(0.04, ge=0, description="steering correction per pixel shift")
    brightness: float = Field(0.25, ge=0, lt=1, description="± relative brightness")
    threads: int = Field(2, ge=1)
    max_samples: int | None = Field(None, ge=1)


def _augment(x: Any, y: Any, cfg: TrainConfig, gen: Any) -> tuple[Any, Any]:
    """Batch augmentation in torch: x (B,[T,]3,H,W), y (B,)."""
    import torch

    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = torch.where(flip.view(-1, *([1] * (x.dim() - 1))), x.flip(-1), x)
    y = torch.where(flip, -y, y)
    if cfg.max_shift:
        shifts = torch.randint(-cfg.max_shift, cfg.max_shift + 1, (b,), generator=gen)
        rolled = torch.stack([torch.roll(x[i], int(s), dims=-1) for i, s in enumerate(shifts)])
        x = rolled
        y = y + cfg.shift_steer * shifts.float()
    if cfg.brightness:
        k = 1 + (torch.rand(b, generator=gen) * 2 - 1) * cfg.brightness
        x = (x * k.view(-1, *([1] * (x.dim() - 1)))).clamp(0, 1)
    return x, y.clamp(-1, 1)


def _sequences(track: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Index array (N', SEQ_LEN) of records forming SEQ_GAP-spaced sequences on one track.

    Records are taken every ``every`` steps; the sequence uses every record whose step is
    SEQ_GAP apart, so it needs ``every`` to divide SEQ_GAP.
    """
    rows = []
    key = {(int(t), int(s)): i for i, (t, s) in enumerate(zip(track, step))}
    for i, (t, s) in enumerate(zip(track, step)):
        idx = [key.get((int(t), int(s) - SEQ_GAP * k)) for k in range(SEQ_LEN - 1, -1, -1)]
        if all(j is not None for j in idx):
            rows.append(idx)
        elif idx[-1] == i:  # start of a track: pad with the first frame
            first = next(j for j in idx if j is not None)
            rows.append([first if j is None else j for j in idx])
    return np.asarray(rows, dtype=np.int64)


def model_path(name: str, cache: str | os.PathLike[str] | None = None) -> Path:
    """Where trained weights of ``name`` live in the cache."""
    return cache_dir(cache) / f"ads-{name}.pt"


class _Samples:
    """The training samples: preprocessed frames, steering labels and, for Chauffeur, the
    frame sequences (indices into the frames) that form one sample each."""

    def __init__(self, name: str, data: dict[str, np.ndarray]) -> None:
        import torch

        self.frames = torch.from_numpy(preprocess(data["frames"]))
        self.labels = torch.from_numpy(data["steering"].astype(np.float32))
        self.seq = _sequences(data["track"], data["step"]) if name == "chauffeur" else None
        self.n = len(self.seq) if self.seq is not None else len(self.frames)

    def batch(self, idx: np.ndarray) -> tuple[Any, Any]:
        """Inputs and labels of the samples ``idx``."""
        import torch

        if self.seq is None:
            return self.frames[idx], self.labels[idx]
        rows = torch.from_numpy(self.seq[idx])
        return self.frames[rows], self.labels[rows[:, -1]]


def _train_epoch(
    model: Any, opt: Any, samples: _Samples, perm: np.ndarray, cfg: TrainConfig, gen: Any, bar: Any
) -> float:
    """One pass over ``perm`` in batches (``bar``: the batch starts); the mean training loss."""
    import torch

    total, count = 0.0, 0
    for start in bar:
        idx = perm[start : start + cfg.batch_size]
        x, y = _augment(*samples.batch(idx), cfg, gen)
        loss = torch.nn.functional.mse_loss(model(x), y)
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += float(loss.detach()) * len(idx)
        count += len(idx)
        bar.set_postfix(loss=f"{total / count:.4f}")
    return total / max(count, 1)


def train_ads(
    name: str,
    data: dict[str, np.ndarray] | None = None,
    config: TrainConfig | None = None,
    cache: str | os.PathLike[str] | None = None,
    progress: bool = True,
    save: bool = True,
) -> tuple[Any, dict[str, float]]:
    """Train ``name`` by behavioural cloning; returns (model, stats) and saves the weights.

    ``data`` defaults to the cached dataset (``deepguard collect``).
    """
    import torch
    from tqdm import tqdm

    cfg = config or TrainConfig()
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    data = data if data is not None else load_dataset(cache=cache)
    t0 = time.perf_counter()
    samples = _Samples(name, data)
    order = np.arange(samples.n)
    if cfg.max_samples and samples.n > cfg.max_samples:
        order = rng.choice(samples.n, cfg.max_samples, replace=False)
    model = build_model(name)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.epochs)
    model.train()
    loss_v = float("nan")
    for epoch in range(cfg.epochs):
        perm = rng.permutation(order)
        bar = tqdm(
            range(0, len(perm), cfg.batch_size),
            desc=f"train {name} {epoch + 1}/{cfg.epochs}",
            disable=not progress,
            leave=False,
        )
        loss_v = _train_epoch(model, opt, samples, perm, cfg, gen, bar)
        sched.step()
    model.eval()
    stats = {"train_loss": loss_v, "seconds": time.perf_counter() - t0, "samples": float(samples.n)}
    if save:
        torch.save(
            {"name": name, "state_dict": model.state_dict(), "stats": stats},
            model_path(name, cache),
        )
    return model, stats


def load_model(name: str, cache: str | os.PathLike[str] | None = None) -> Any:
    """Load trained weights (``weights_only=True``).

    Raises :class:`ArtifactMissing` when there are none, and :class:`TestbedError` naming the
    file when they cannot be loaded (truncated or corrupt file, a pickle payload refused by
    ``weights_only``, weights of another architecture).
    """
    import pickle

    import torch

    path = model_path(name, cache)
    if not path.exists():
        raise ArtifactMissing(f"no weights at {path}: run `deepguard train-ads --model {name}`")
    model = build_model(name)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        model.load_state_dict(ckpt["state_dict"])
    except (RuntimeError, OSError, EOFError, KeyError, TypeError, pickle.UnpicklingError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
        raise TestbedError(
            f"cannot load the {name} weights at {path}: {type(exc).__name__}: {first[:200]}"
        ) from None
    model.eval()
    return model


class ADSConfig(BaseModel):
    """Speed control of an ADS driver (the model steers)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    v_max: float = Field(20.0, gt=0)
    v_min: float = Field(11.0, gt=0)
    threads: int = Field(1, ge=1)


class ADSDriver:
    """A trained model as a driver: ``act(frame, speed) -> np.array([steer, gas, brake])``.

    >>> drv = ADSDriver(build_model("dave2"), "dave2")
    >>> drv.act(np.zeros((96, 96, 3), np.uint8), speed=0.0).shape
    (3,)
    """

    def __init__(self, model: Any, name: str, config: ADSConfig | None = None) -> None:
        import torch

        self.model, self.name = model.eval(), name
        self.config = config or ADSConfig()
        torch.set_num_threads(self.config.threads)
        self._torch = torch
        self._feats: deque[Any] = deque(maxlen=(SEQ_LEN - 1) * SEQ_GAP + 1)

    @classmethod
    def load(
        cls, name: str, cache: str | os.PathLike[str] | None = None, config: ADSConfig | None = None
    ) -> ADSDriver:
        """Driver for the cached weights of ``name``."""
        return cls(load_model(name, cache), name, config)

    def reset(self) -> None:
        """Forget the frame history (Chauffeur)."""
        self._feats.clear()

    def steer(self, frame: np.ndarray) -> float:
        """Predicted steering for one uint8 frame."""
        torch = self._torch
        with torch.inference_mode():
            x = torch.from_numpy(preprocess(frame)).unsqueeze(0)
            if self.name != "chauffeur":
                return float(self.model(x)[0].clamp(-1, 1))
            self._feats.append(self.model.features(x))
            while len(self._feats) < self._feats.maxlen:
                self._feats.appendleft(self._feats[0])
            seq = torch.stack([self._feats[i] for i in range(0, len(self._feats), SEQ_GAP)], 1)
            return float(self.model.from_features(seq)[0].clamp(-1, 1))

    def act(self, frame: np.ndarray, speed: float) -> np.ndarray:
        """Command (steer, gas, brake) for ``frame`` at ``speed`` (m/s)."""
        s = self.steer(frame)
        c = self.config
        gas, brake = speed_command(speed, steer_speed_target(s, c.v_max, c.v_min))
        return np.array([s, gas, brake], dtype=np.float64)
