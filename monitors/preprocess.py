"""Frame preprocessing shared by every detector: uint8 HWC in, crop, resize, scale.

The configuration is a frozen pydantic model stored in a monitor's metadata, so a loaded monitor
preprocesses exactly as it was trained.

>>> import numpy as np
>>> p = Preprocessing(input_shape=(96, 96, 3))
>>> p.output_shape
(3, 42, 48)
>>> p.apply(np.zeros((2, 96, 96, 3), dtype=np.uint8)).shape
torch.Size([2, 3, 42, 48])
"""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F
from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["Preprocessing"]


class Preprocessing(BaseModel):
    """How raw frames become network input.

    ``input_shape`` is the raw ``(H, W, C)`` frame shape; ``crop`` removes
    ``(top, bottom, left, right)`` pixels (default: CarRacing's 12-row indicator bar at the
    bottom); ``resize`` is the ``(H, W)`` after cropping (area averaging, ``None`` keeps the
    cropped size); pixel values are multiplied by ``scale`` (default 1/255, so inputs lie in
    [0, 1]).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    input_shape: tuple[int, int, int] = (96, 96, 3)
    crop: tuple[int, int, int, int] = (0, 12, 0, 0)
    resize: tuple[int, int] | None = (42, 48)
    scale: float = Field(default=1.0 / 255.0, gt=0)

    @model_validator(mode="after")
    def _check(self) -> Preprocessing:
        h, w, c = self.input_shape
        top, bottom, left, right = self.crop
        if min(h, w, c) < 1 or min(self.crop) < 0:
            raise ValueError("input_shape must be positive and crop non-negative")
        if h - top - bottom < 1 or w - left - right < 1:
            raise ValueError(f"crop {self.crop} removes the whole {self.input_shape} frame")
        if self.resize is not None and min(self.resize) < 1:
            raise ValueError("resize must be positive")
        return self

    @property
    def cropped_hw(self) -> tuple[int, int]:
        """Height and width after cropping."""
        h, w, _ = self.input_shape
        top, bottom, left, right = self.crop
        return h - top - bottom, w - left - right

    @property
    def output_shape(self) -> tuple[int, int, int]:
        """Network input shape ``(C, H, W)``."""
        hw = self.resize if self.resize is not None else self.cropped_hw
        return (self.input_shape[2], hw[0], hw[1])

    @property
    def dim(self) -> int:
        """Number of input values per frame (C·H·W)."""
        c, h, w = self.output_shape
        return c * h * w

    def apply(self, frames: np.ndarray | torch.Tensor) -> torch.Tensor:
        """Turn ``(N, H, W, C)`` frames (uint8, or float pixel values) into ``(N, C, H', W')``.

        >>> Preprocessing(input_shape=(8, 8, 3), crop=(0, 0, 0, 0), resize=None).apply(
        ...     np.full((1, 8, 8, 3), 255, np.uint8)).max().item()
        1.0
        """
        x = torch.as_tensor(frames)
        if x.ndim == 3:
            x = x.unsqueeze(0)
        h, w, _ = self.input_shape
        top, bottom, left, right = self.crop
        x = x[:, top : h - bottom, left : w - right, :]
        x = x.permute(0, 3, 1, 2).to(torch.float32)
        if self.resize is not None and tuple(self.resize) != self.cropped_hw:
            x = F.interpolate(x, size=tuple(self.resize), mode="area")
        return (x * self.scale).contiguous()
