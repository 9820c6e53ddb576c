"""``sae``: the simple autoencoder, D → 256 (ReLU) → D (sigmoid), one hidden layer.

D = C·H·W of the preprocessed frame. :class:`DenseAENet` is the fully connected network the
``dae`` and ``denoising`` detectors deepen.

>>> import torch
>>> DenseAENet(12, (4, 2))(torch.rand(3, 3, 2, 2)).shape
torch.Size([3, 3, 2, 2])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .base import Detector

__all__ = ["DenseAENet", "SimpleAutoencoder"]


class DenseAENet(nn.Module):
    """Fully connected autoencoder: ``dim → hidden… → dim``, ReLU between layers, a sigmoid
    output; frames are flattened in and reshaped out."""

    def __init__(self, dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        widths = [dim, *hidden]
        enc: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            enc += [nn.Linear(a, b), nn.ReLU()]
        dec: list[nn.Module] = []
        rev = widths[::-1]
        for a, b in zip(rev[:-1], rev[1:]):
            dec += [nn.Linear(a, b), nn.ReLU()]
        dec[-1] = nn.Sigmoid()
        self.encoder = nn.Sequential(*enc)
        self.decoder = nn.Sequential(*dec)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x.flatten(1))).view_as(x)


class SimpleAutoencoder(Detector):
    """The ``sae`` detector (SelfOracle's SAE with a narrower hidden layer)."""

    name = "sae"
    default_hidden = (256,)

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """:class:`DenseAENet` with one hidden layer."""
        return DenseAENet(self.preprocessing.dim, hidden)
