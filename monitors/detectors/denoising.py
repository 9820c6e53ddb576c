"""``denoising``: the ``dae`` layers, trained to reconstruct clean frames from frames with
Gaussian noise (``noise_std``, default 0.1) added and clipped to [0, 1]; scored on clean frames.

>>> DenoisingAutoencoder.default_hidden == DeepAutoencoder.default_hidden
True
"""

from __future__ import annotations

import torch
from torch import nn

from .dae import DeepAutoencoder

__all__ = ["DenoisingAutoencoder"]


class DenoisingAutoencoder(DeepAutoencoder):
    """The ``denoising`` detector."""

    name = "denoising"

    def training_loss(
        self, net: nn.Module, xb: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """MSE between the clean batch and the reconstruction of its noisy copy."""
        noise = torch.randn(xb.shape, generator=generator)
        noisy = (xb + self.config.noise_std * noise).clamp(0, 1)
        return ((net(noisy) - xb) ** 2).mean()
