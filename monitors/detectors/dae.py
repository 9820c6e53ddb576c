"""``dae``: the deep autoencoder, D → 256 → 128 → 64 → 32 → 64 → 128 → 256 → D (ReLU, sigmoid
output), trained to reconstruct its input (the eq.-5 MSE).

>>> DeepAutoencoder.default_hidden
(256, 128, 64, 32)
"""

from __future__ import annotations

from torch import nn

from .base import Detector
from .sae import DenseAENet

__all__ = ["DeepAutoencoder"]


class DeepAutoencoder(Detector):
    """The ``dae`` detector."""

    name = "dae"
    default_hidden = (256, 128, 64, 32)

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """:class:`~deepguard.monitors.detectors.sae.DenseAENet` with the deep layer stack."""
        return DenseAENet(self.preprocessing.dim, hidden)
