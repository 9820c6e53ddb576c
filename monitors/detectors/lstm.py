"""``lstm``: a sequence autoencoder over windows of ``window`` frames (default 5).

Each frame D → 128 (ReLU), an LSTM encoder (hidden 64), the last state repeated ``window``
times into an LSTM decoder (hidden 64), then 64 → D (sigmoid). The error of frame t is eq. 5 for
the last frame of the window ending at t (earlier frames padded by repeating the first frame).

>>> import torch
>>> windows_ending_at(torch.arange(4.0)[:, None], torch.tensor([0, 3]), 3).squeeze(-1)
tensor([[0., 0., 0.],
        [1., 2., 3.]])
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from .base import Detector

__all__ = ["LSTMAENet", "LSTMAutoencoder", "windows_ending_at"]


def windows_ending_at(x: torch.Tensor, ends: torch.Tensor, window: int) -> torch.Tensor:
    """``(B, window, D)`` windows of the flattened frames of ``x`` ending at indices ``ends``
    (indices before 0 repeat frame 0)."""
    offs = torch.arange(-window + 1, 1)
    idx = (ends[:, None] + offs[None, :]).clamp(min=0)
    return x.flatten(1)[idx]


class LSTMAENet(nn.Module):
    """Frame embedding, LSTM encoder, repeated last state, LSTM decoder, frame output."""

    def __init__(self, dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        embed, state = hidden[0], hidden[-1]
        self.embed = nn.Sequential(nn.Linear(dim, embed), nn.ReLU())
        self.enc = nn.LSTM(embed, state, batch_first=True)
        self.dec = nn.LSTM(state, state, batch_first=True)
        self.out = nn.Sequential(nn.Linear(state, dim), nn.Sigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # x: (B, T, D)
        _, (h, _) = self.enc(self.embed(x))
        z = h[-1].unsqueeze(1).expand(-1, x.shape[1], -1).contiguous()
        y, _ = self.dec(z)
        return self.out(y)


class LSTMAutoencoder(Detector):
    """The ``lstm`` detector: samples are windows, the newest frame's error counts."""

    name = "lstm"
    default_hidden = (128, 64)
    default_options: dict[str, Any] = {"window": 5}

    @property
    def window(self) -> int:
        """``config.window`` frames per sample."""
        return self.config.window

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """:class:`LSTMAENet` over flattened frames."""
        return LSTMAENet(self.preprocessing.dim, hidden)

    def training_ids(self, n_train: int) -> torch.Tensor:
        """Windows ending at a frame with ``window - 1`` frames before it (all frames if the
        training set is shorter than a window)."""
        ids = torch.arange(self.window - 1, n_train)
        return ids if len(ids) else torch.arange(n_train)

    def training_batch(self, x: torch.Tensor, ids: torch.Tensor) -> torch.Tensor:
        """The windows ending at ``ids``."""
        return windows_ending_at(x, ids, self.window)

    def frame_errors(self, net: nn.Module, x: torch.Tensor, start: int, stop: int) -> torch.Tensor:
        """Eq. 5 for the newest frame of the window ending at each of frames ``start:stop``."""
        w = windows_ending_at(x, torch.arange(start, stop), self.window)
        return ((net(w)[:, -1] - w[:, -1]) ** 2).mean(1)

    def newest_error(self, net: nn.Module, window: torch.Tensor) -> float:
        """Eq. 5 for the last frame of a ``(T, D)`` window."""
        w = window.unsqueeze(0)
        return float(((net(w)[0, -1] - w[0, -1]) ** 2).mean())
