"""Online scoring: :class:`ErrorStream`, one frame in, its eq.-5 error out.

Made by :meth:`Detector.stream() <deepguard.monitors.Detector.stream>`; the
:class:`~deepguard.monitors.Monitor` steps one per run.
"""

from __future__ import annotations

from collections import deque
from typing import TYPE_CHECKING

import numpy as np
import torch

if TYPE_CHECKING:  # pragma: no cover
    from .base import Detector

__all__ = ["ErrorStream"]


class ErrorStream:
    """Online scoring of one detector: ``update(frame)`` preprocesses one checked ``(H, W, C)``
    frame (uint8, or float32 pixel values) and returns its eq.-5 error; a detector with
    ``window`` > 1 keeps the last frames (the first frame repeated until the window fills).
    ``reset()`` starts a new run.

    >>> import numpy as np
    >>> from deepguard.monitors import make_detector
    >>> det = make_detector("sae", input_shape=(8, 8, 3), crop=(0, 0, 0, 0), resize=None)
    >>> det.net_ = det.build()
    >>> stream = det.stream()
    >>> error = stream.update(np.zeros((8, 8, 3), np.uint8))
    >>> error == float(det.decision_function(np.zeros((1, 8, 8, 3), np.uint8))[0])
    True
    """

    def __init__(self, detector: Detector) -> None:
        self.detector = detector
        self._window = detector.window
        self._frames: deque[torch.Tensor] = deque(maxlen=self._window)

    def update(self, frame: np.ndarray) -> float:
        """The error of ``frame``, the newest of the run."""
        det = self.detector
        x = det.preprocessing.apply(frame[None])
        if self._window == 1:
            return det.error_window(x)
        self._frames.append(x.reshape(-1))
        items = list(self._frames)
        items = [items[0]] * (self._window - len(items)) + items
        return det.error_window(torch.stack(items))

    def reset(self) -> None:
        """Forget the frames of the run."""
        self._frames.clear()
