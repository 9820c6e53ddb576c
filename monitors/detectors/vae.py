"""``vae``: the variational autoencoder, D → 256 (ReLU) → μ, log σ² (latent 16) → 256 (ReLU) →
D (sigmoid).

Loss = eq.-5 MSE + ``beta``·KL/D (SelfOracle's VAE drops the KL term; set ``beta=0`` for that),
with z = μ + σ·ε and ε drawn from the training generator; scoring uses the mean μ (no
sampling), so scores are deterministic.

>>> import torch
>>> rec, mu, logvar = VAENet(12, (6,), 2)(torch.rand(4, 3, 2, 2))
>>> rec.shape, mu.shape
(torch.Size([4, 3, 2, 2]), torch.Size([4, 2]))
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import torch
from torch import nn

from .base import Detector

__all__ = ["VAENet", "VariationalAutoencoder"]


class VAENet(nn.Module):
    """Encoder to (μ, log σ²), decoder from z; ``forward(x, noise)`` returns the reconstruction,
    μ and log σ² (``noise=None``: z = μ)."""

    def __init__(self, dim: int, hidden: Sequence[int], latent: int) -> None:
        super().__init__()
        inter = hidden[0]
        self.enc = nn.Sequential(nn.Linear(dim, inter), nn.ReLU())
        self.mu = nn.Linear(inter, latent)
        self.logvar = nn.Linear(inter, latent)
        self.dec = nn.Sequential(
            nn.Linear(latent, inter), nn.ReLU(), nn.Linear(inter, dim), nn.Sigmoid()
        )

    def forward(
        self, x: torch.Tensor, noise: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.enc(x.flatten(1))
        mu, logvar = self.mu(h), self.logvar(h)
        z = mu if noise is None else mu + torch.exp(0.5 * logvar) * noise
        return self.dec(z).view_as(x), mu, logvar


class VariationalAutoencoder(Detector):
    """The ``vae`` detector."""

    name = "vae"
    default_hidden = (256,)
    default_options: dict[str, Any] = {"latent": 16}

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """:class:`VAENet` with ``config.latent`` latent dimensions."""
        return VAENet(self.preprocessing.dim, hidden, self.config.latent)

    def reconstruct(self, net: nn.Module, x: torch.Tensor) -> torch.Tensor:
        """The decoding of the mean μ."""
        return net(x)[0]

    def training_loss(
        self, net: nn.Module, xb: torch.Tensor, generator: torch.Generator
    ) -> torch.Tensor:
        """Mean over the batch of eq.-5 MSE + ``beta``·KL(q(z|x) ‖ N(0, I)) / D."""
        noise = torch.randn(xb.shape[0], self.config.latent, generator=generator)
        rec, mu, logvar = net(xb, noise)
        mse = ((rec - xb) ** 2).flatten(1).mean(1)
        kl = -0.5 * (1 + logvar - mu**2 - logvar.exp()).sum(1)
        return (mse + self.config.beta * kl / self.preprocessing.dim).mean()
