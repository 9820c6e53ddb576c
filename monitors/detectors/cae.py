"""``cae``: the convolutional autoencoder, conv 3→32→16→8 (3×3, stride 2, ReLU) and a mirrored
decoder of 3×3 stride-2 transposed convs 8→16→32→3 back to the exact stage sizes, sigmoid
output.

>>> import torch
>>> ConvAENet((3, 7, 10), (4, 2))(torch.rand(1, 3, 7, 10)).shape
torch.Size([1, 3, 7, 10])
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .base import Detector

__all__ = ["ConvAENet", "ConvAutoencoder"]


class ConvAENet(nn.Module):
    """Conv encoder (3×3, stride 2) and a mirrored transposed-conv decoder.

    Each decoder stage is a 3×3 transposed convolution with stride 2 whose ``output_padding``
    restores the exact size of the matching encoder stage (odd sizes included), so the output
    has the input's shape without cropping. (Nearest upsampling + conv, the Keras idiom, costs
    about 5× more per training step on a CPU for the same receptive field.)
    """

    def __init__(self, shape: tuple[int, int, int], channels: Sequence[int]) -> None:
        super().__init__()
        c, h, w = shape
        sizes = [(h, w)]
        enc: list[nn.Module] = []
        prev = c
        for ch in channels:
            enc += [nn.Conv2d(prev, ch, 3, stride=2, padding=1), nn.ReLU()]
            h, w = (h + 1) // 2, (w + 1) // 2
            sizes.append((h, w))
            prev = ch
        self.encoder = nn.Sequential(*enc)
        outs = [*channels[::-1][1:], c]
        dec: list[nn.Module] = []
        for i, ch in enumerate(outs):
            (hi, wi), (ho, wo) = sizes[-1 - i], sizes[-2 - i]
            pad = (ho - (2 * hi - 1), wo - (2 * wi - 1))
            dec.append(nn.ConvTranspose2d(prev, ch, 3, stride=2, padding=1, output_padding=pad))
            dec.append(nn.Sigmoid() if i == len(outs) - 1 else nn.ReLU())
            prev = ch
        self.decoder = nn.Sequential(*dec)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x))


class ConvAutoencoder(Detector):
    """The ``cae`` detector."""

    name = "cae"
    default_hidden = (32, 16, 8)

    def build_network(self, hidden: tuple[int, ...]) -> nn.Module:
        """:class:`ConvAENet` over the ``(C, H, W)`` preprocessed frame."""
        return ConvAENet(self.preprocessing.output_shape, hidden)
