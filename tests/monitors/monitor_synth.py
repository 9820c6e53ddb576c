"""Synthetic road-like frames and perturbations for the monitor tests (numpy only)."""

from __future__ import annotations

import numpy as np

SHAPE = (40, 48, 3)
PRE = {"input_shape": SHAPE, "crop": (0, 4, 0, 0), "resize": (18, 24)}


def road_frames(n: int, seed: int = 0, shape: tuple[int, int, int] = SHAPE) -> np.ndarray:
    """Road-like frames: grass, a grey road band drifting left/right, a lane mark, noise."""
    rng = np.random.default_rng(seed)
    h, w, _ = shape
    out = np.empty((n, h, w, 3), dtype=np.int16)
    out[...] = (60, 150, 60)
    cols = np.arange(w)
    for i in range(n):
        centre = w / 2 + (w / 5) * np.sin(i / 25 + seed)
        out[i, :, np.abs(cols - centre) < w / 5] = (105, 105, 105)
        out[i, :, np.abs(cols - centre) < 1] = (230, 230, 230)
        out[i, h - 4 :] = 0  # indicator bar (cropped away)
    out += rng.integers(-6, 7, size=out.shape)
    return np.clip(out, 0, 255).astype(np.uint8)


def fog(frames: np.ndarray, amount: float = 0.7) -> np.ndarray:
    return (frames * (1 - amount) + 220 * amount).astype(np.uint8)


def night(frames: np.ndarray, amount: float = 0.8) -> np.ndarray:
    return (frames * (1 - amount)).astype(np.uint8)


def snow(frames: np.ndarray, seed: int = 1) -> np.ndarray:
    rng = np.random.default_rng(seed)
    out = frames.copy()
    flakes = rng.random(frames.shape[:3]) < 0.25
    out[flakes] = 255
    return out
