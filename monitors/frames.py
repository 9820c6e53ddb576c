"""Which frames a :class:`~deepguard.monitors.Monitor` scores: one check for ``step`` and for
``score_batch``, so both refuse exactly the same frames.

A frame is scored when it is a numpy array of the detector's ``(H, W, C)`` shape with dtype
uint8, or a float dtype whose pixels are all finite and within [0, 255] (converted to float32).
Anything else (another dtype, such as int32 with huge or negative values, NaN or infinite
pixels, the wrong shape, not an array) is a fault, with the reason as text.

>>> import numpy as np
>>> check_frame(np.zeros((2, 2, 3), np.uint8), (2, 2, 3)).dtype
dtype('uint8')
>>> check_frame(np.full((2, 2, 3), -1.0), (2, 2, 3))
'float frame pixels outside [0, 255]'
>>> batch = check_frames(np.array([[[[0]]], [[[np.nan]]]]), (1, 1, 1))
>>> batch.index.tolist(), batch.reasons
([0], ('', 'frame has NaN or infinite pixels'))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from .errors import DetectorError

__all__ = ["CheckedFrames", "check_frame", "check_frames"]


def check_frame(frame: object, shape: tuple[int, ...]) -> np.ndarray | str:
    """The frame ready for preprocessing (contiguous uint8 or float32), or why it is refused."""
    if not isinstance(frame, np.ndarray):
        return f"frame is a {type(frame).__name__}, not a numpy array"
    if frame.shape != shape:
        return f"frame shape {frame.shape} != expected {shape}"
    if frame.dtype != np.uint8:
        if frame.dtype.kind != "f":
            return f"frame dtype {frame.dtype} is not uint8 or float"
        if not np.isfinite(frame).all():
            return "frame has NaN or infinite pixels"
        if frame.min() < 0 or frame.max() > 255:
            return "float frame pixels outside [0, 255]"
        frame = frame.astype(np.float32)
    return np.ascontiguousarray(frame)


class CheckedFrames(NamedTuple):
    """A checked batch: the scorable frames stacked in order, their positions in the batch,
    and one reason per frame of the batch (``""`` for a scorable frame)."""

    frames: np.ndarray
    index: np.ndarray
    reasons: tuple[str, ...]


def check_frames(frames: Sequence[object] | np.ndarray, shape: tuple[int, ...]) -> CheckedFrames:
    """:func:`check_frame` on every frame of a time-ordered batch (``(N, H, W, C)`` array or a
    sequence of frames); ``DetectorError`` if ``frames`` is not a sequence at all."""
    if isinstance(frames, np.ndarray):
        if frames.ndim == 0:
            raise DetectorError("a batch is a sequence of frames, got a 0-d array")
        if frames.dtype == np.uint8 and frames.shape[1:] == shape:  # every frame is scorable
            return CheckedFrames(frames, np.arange(len(frames)), ("",) * len(frames))
    try:
        items = list(frames)
    except TypeError:
        raise DetectorError(
            f"a batch is a sequence of frames, got a {type(frames).__name__}"
        ) from None
    checked = [check_frame(f, shape) for f in items]
    good = [c for c in checked if not isinstance(c, str)]
    index = np.array([i for i, c in enumerate(checked) if not isinstance(c, str)], dtype=np.int64)
    stacked = np.stack(good) if good else np.empty((0, *shape), dtype=np.uint8)
    reasons = tuple(c if isinstance(c, str) else "" for c in checked)
    return CheckedFrames(stacked, index, reasons)
