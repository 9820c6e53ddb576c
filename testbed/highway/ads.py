"""The highway ADS: a small network trained by behaviour cloning on the expert's drives. It
fuses the rendered grayscale view (the two frames of the ``camera`` observation of
:class:`~deepguard.testbed.highway.env.HighwayDrive`) with the radar (own speed, gap and
closing speed) and gives steering and acceleration, as a camera + radar ADS does.

The network, one ``nn.Sequential``: the camera trunk (2×2 average pool, 5×5/2 conv 16, 5×5/2
conv 32, 3×3/2 conv 48, ELU) concatenated with the radar, dropout 0.3, dense 64 (ELU),
dropout 0.3, dense 2 (steer, acceleration / its range). Its input is one flat vector
(:func:`preprocess`: the camera's 2 × 96 × 96 values in [0, 1], then the 3 radar values), so
that :class:`deepguard.monitors.uncertainty.MCDropout` applies to it as to any ADS with dropout
(the trunk, before the first dropout, runs once per frame).

>>> import torch
>>> build_cnn()(torch.zeros(2, INPUT_SIZE)).shape
torch.Size([2, 2])
>>> obs = {"camera": np.zeros((96, 96, 2), np.uint8), "radar": np.zeros(3, np.float32)}
>>> CnnDriver(build_cnn()).act(obs).shape
(3,)
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from deepguard.testbed.errors import ArtifactMissing, TestbedError

from .env import FRAME

__all__ = [
    "ADS_NAME",
    "INPUT_SIZE",
    "BCConfig",
    "CnnDriver",
    "build_cnn",
    "preprocess",
    "train_cnn",
]

#: The ADS's name in the campaign's rows.
ADS_NAME = "cnn"
WEIGHTS = "cnn.pt"
CAMERA_SIZE = 2 * FRAME * FRAME
#: Length of the network's flat input vector.
INPUT_SIZE = CAMERA_SIZE + 3


def preprocess(obs: Any) -> np.ndarray:
    """An observation (``{"camera": 96 × 96 × 2 uint8, "radar": 3 floats}``) → the network's
    flat float32 input (:data:`INPUT_SIZE` values).

    >>> obs = {"camera": np.full((96, 96, 2), 255, np.uint8), "radar": np.ones(3, np.float32)}
    >>> x = preprocess(obs); x.shape, float(x.max())
    ((18435,), 1.0)
    """
    try:
        camera, radar = np.asarray(obs["camera"]), np.asarray(obs["radar"], np.float32)
    except (KeyError, TypeError, IndexError) as exc:
        raise TestbedError(f"expected a camera + radar observation: {exc}") from None
    if camera.shape != (FRAME, FRAME, 2) or radar.shape != (3,):
        raise TestbedError(f"bad observation shapes {camera.shape} / {radar.shape}")
    flat = np.moveaxis(camera, -1, 0).astype(np.float32).ravel() / 255.0
    return np.concatenate([flat, radar])


def build_cnn() -> Any:
    """A freshly initialised network (module doc)."""
    import torch
    import torch.nn as nn

    class Trunk(nn.Module):
        """Camera convolutions, then the radar appended."""

        def __init__(self) -> None:
            super().__init__()
            self.camera = nn.Sequential(
                nn.AvgPool2d(2),
                nn.Conv2d(2, 16, 5, stride=2),
                nn.ELU(),
                nn.Conv2d(16, 32, 5, stride=2),
                nn.ELU(),
                nn.Conv2d(32, 48, 3, stride=2),
                nn.ELU(),
                nn.Flatten(),
            )

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            image = x[:, :CAMERA_SIZE].reshape(-1, 2, FRAME, FRAME)
            return torch.cat([self.camera(image), x[:, CAMERA_SIZE:] * 4.0], dim=1)

    return nn.Sequential(
        Trunk(),
        nn.Dropout(0.3),
        nn.Linear(48 * 4 * 4 + 3, 64),
        nn.ELU(),
        nn.Dropout(0.3),
        nn.Linear(64, 2),
    )


class BCConfig(BaseModel):
    """Behaviour-cloning hyper-parameters."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    epochs: int = Field(12, ge=1)
    batch_size: int = Field(64, ge=1)
    lr: float = Field(1e-3, gt=0)
    seed: int = 0
    threads: int = Field(1, ge=1)
    #: Weight of the acceleration in the loss (its errors matter as much as the steering's).
    accel_weight: float = Field(1.0, gt=0)


def targets(actions: np.ndarray, max_accel: float, max_brake: float) -> np.ndarray:
    """Expert commands ``(steer, throttle, brake)`` → the network's targets (steer,
    acceleration / its range).

    >>> targets(np.array([[0.5, 0.5, 0.0], [0.0, 0.0, 0.5]]), 3.0, 6.0).tolist()
    [[0.5, 0.25], [0.0, -0.5]]
    """
    scale = max(max_accel, max_brake)
    accel = actions[:, 1] * max_accel - actions[:, 2] * max_brake
    return np.stack([actions[:, 0], accel / scale], axis=1).astype(np.float32)


def train_cnn(
    camera: np.ndarray,
    radar: np.ndarray,
    labels: np.ndarray,
    cfg: BCConfig | None = None,
    progress: bool = False,
) -> tuple[Any, dict[str, float]]:
    """Fit :func:`build_cnn` to the observations (``camera`` N × 96 × 96 × 2 uint8, ``radar``
    N × 3) and ``labels`` (N × 2, see :func:`targets`) with Adam and an MSE loss; returns the
    model (eval mode) and its last epoch's training loss."""
    import torch

    cfg = cfg or BCConfig()
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        gen = torch.Generator().manual_seed(cfg.seed)
        torch.manual_seed(cfg.seed)
        model = build_cnn()
        opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
        x = torch.from_numpy(np.ascontiguousarray(np.moveaxis(camera, -1, 1)))
        r = torch.from_numpy(np.asarray(radar, np.float32))
        y = torch.from_numpy(np.asarray(labels, np.float32))
        w = torch.tensor([1.0, cfg.accel_weight])
        loss_value = float("nan")
        for epoch in range(cfg.epochs):
            model.train()
            order = torch.randperm(len(x), generator=gen)
            total = 0.0
            for start in range(0, len(x), cfg.batch_size):
                idx = order[start : start + cfg.batch_size]
                xb = torch.cat([x[idx].reshape(len(idx), -1).float() / 255.0, r[idx]], dim=1)
                loss = (((model(xb) - y[idx]) ** 2) * w).mean()
                opt.zero_grad()
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(idx)
            loss_value = total / len(x)
            if progress:
                print(f"  cnn epoch {epoch + 1}/{cfg.epochs}: loss {loss_value:.5f}", flush=True)
    finally:
        torch.set_num_threads(threads)
    return model.eval(), {"loss": loss_value, "samples": float(len(x))}


def save_cnn(model: Any, folder: str | os.PathLike[str]) -> Path:
    """Write the weights (``cnn.pt``, a ``state_dict``); returns the file."""
    import torch

    path = Path(folder) / WEIGHTS
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(model.state_dict(), path)
    return path


def load_cnn(folder: str | os.PathLike[str]) -> Any:
    """The cached network of ``folder``; :class:`ArtifactMissing` when it is not there."""
    import torch

    path = Path(folder) / WEIGHTS
    if not path.is_file():
        raise ArtifactMissing(f"no highway ADS weights at {path}")
    model = build_cnn()
    model.load_state_dict(torch.load(path, weights_only=True))
    return model.eval()


def weights_digest(folder: str | os.PathLike[str]) -> str:
    """sha256 of the cached weights (what the campaign's results are computed with)."""
    return hashlib.sha256((Path(folder) / WEIGHTS).read_bytes()).hexdigest()


class CnnDriver:
    """The network as a driver: ``act(obs) -> (steer, throttle, brake)``."""

    def __init__(self, model: Any, max_accel: float = 3.0, max_brake: float = 6.0) -> None:
        import torch

        self.model, self.torch = model.eval(), torch
        self.max_accel, self.max_brake = max_accel, max_brake
        self.scale = max(max_accel, max_brake)

    def reset(self) -> None:
        """The network is stateless (the observation holds two frames)."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The command for one observation."""
        torch = self.torch
        with torch.inference_mode():
            out = self.model(torch.from_numpy(preprocess(obs)).unsqueeze(0))[0]
        steer = float(out[0].clamp(-1, 1))
        accel = float(out[1].clamp(-1, 1)) * self.scale
        throttle = min(max(accel / self.max_accel, 0.0), 1.0)
        brake = min(max(-accel / self.max_brake, 0.0), 1.0)
        return np.array([steer, throttle, brake], dtype=np.float64)
