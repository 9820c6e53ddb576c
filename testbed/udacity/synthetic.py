"""Generated Udacity-simulator recordings: 320×160 road frames and a ``driving_log.csv``.

For trying the bridge without the simulator (and for its tests): a gray road with lane lines
under a sky, its centre line offset and curved from frame to frame along a smooth random
drive, with the steering that brings the car back to the centre. ``fog`` blends the frames
towards white (an anomaly for a monitor trained on clear frames).

>>> import tempfile
>>> folder = write_recording(tempfile.mkdtemp(), frames=3, seed=1)
>>> from deepguard.monitors import load_udacity
>>> log = load_udacity(folder)
>>> log.frames.shape, log.steering.shape
((3, 160, 320, 3), (3,))
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from .protocol import FRAME_SHAPE

__all__ = ["road_frame", "write_recording"]

HORIZON = 58  # first row of the ground


def road_frame(
    offset: float, curve: float, rng: np.random.Generator | None = None, fog: float = 0.0
) -> np.ndarray:
    """One 160×320 frame: the road's centre ``offset`` (in [-1, 1], right positive) at the
    bottom and its ``curve`` (same unit) at the horizon; ``fog`` in [0, 1].

    >>> road_frame(0.0, 0.0).shape
    (160, 320, 3)
    """
    height, width, _ = FRAME_SHAPE
    img = np.empty(FRAME_SHAPE, dtype=np.float32)
    img[:HORIZON] = (150, 190, 235)
    img[HORIZON:] = (70, 120, 60)
    rows = np.arange(HORIZON, height, dtype=np.float32)
    t = (rows - HORIZON) / (height - 1 - HORIZON)
    centre = width / 2 + (curve * 90.0) * (1 - t) ** 2 + offset * 110.0 * t
    half = 8.0 + 150.0 * t
    x = np.arange(width, dtype=np.float32)[None, :]
    dist = np.abs(x - centre[:, None])
    ground = img[HORIZON:]
    ground[dist < half[:, None]] = (105, 105, 110)
    lines = np.abs(dist - 0.85 * half[:, None]) < (1.0 + 2.0 * t[:, None])
    ground[lines] = (235, 235, 235)
    if rng is not None:
        img += rng.normal(0.0, 4.0, img.shape).astype(np.float32)
    if fog:
        img = (1.0 - fog) * img + fog * 245.0
    return np.clip(img, 0, 255).astype(np.uint8)


def write_recording(
    folder: str | os.PathLike[str],
    frames: int = 200,
    seed: int = 0,
    fog: float = 0.0,
    speed: float = 20.0,
) -> Path:
    """Write ``frames`` frames to ``folder/IMG/*.jpg`` and ``folder/driving_log.csv``
    (header ``center,left,right,steering,throttle,brake,speed``); returns ``folder``."""
    from PIL import Image

    root = Path(folder)
    (root / "IMG").mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    offset, curve = 0.0, 0.0
    lines = ["center,left,right,steering,throttle,brake,speed"]
    for i in range(frames):
        curve = float(np.clip(0.95 * curve + rng.normal(0.0, 0.08), -1.0, 1.0))
        offset = float(np.clip(0.9 * offset + rng.normal(0.0, 0.06), -0.8, 0.8))
        steering = float(np.clip(0.6 * curve + 0.5 * offset, -1.0, 1.0))
        name = f"center_{i:05d}.jpg"
        Image.fromarray(road_frame(offset, curve, rng, fog)).save(root / "IMG" / name, quality=90)
        v = speed + float(rng.normal(0.0, 0.5))
        lines.append(f"IMG/{name},,,{steering:.5f},0.3,0.0,{v:.4f}")
    (root / "driving_log.csv").write_text("\n".join(lines) + "\n")
    return root
