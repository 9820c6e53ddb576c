"""The networks of the ADS models DAVE-2, Epoch and Chauffeur (torch, imported when built).

Layers follow SelfOracle's Keras definitions, scaled to CarRacing's 96×96 frame (the bottom
12 indicator rows are cropped: input 3×84×96, values in [0, 1]):

* ``dave2``: 5×5/2 conv 24, 36, 48, 3×3 conv 64, 64 (ELU), dropout 0.5, dense 100-50-10-1.
* ``epoch``: (3×3 conv, ReLU, 2×2 max-pool, dropout) × 32, 64, 128, dense 1024, dropout 0.5,
  dense 1; on a 2× average-pooled input (42×48) to keep the dense layer CPU-sized.
* ``chauffeur``: conv 16 (5×5), 20 (5×5), 40 (3×3), 60 (3×3), 80 (2×2), 128 (2×2) with 2×2
  max-pools (first conv strided), a 64-d frame feature, then a GRU(64) over the features of the
  last 4 frames taken 2 steps apart (the original's LSTM over CNN features, made small).

The models output the steering only (:mod:`.models` trains them and drives with them).

>>> import torch
>>> build_model("dave2")(torch.zeros(2, 3, 84, 96)).shape
torch.Size([2])
>>> build_model("chauffeur")(torch.zeros(2, 4, 3, 84, 96)).shape
torch.Size([2])
"""

from __future__ import annotations

from typing import Any

from .errors import TestbedError
from .names import MODEL_NAMES


def _nn() -> Any:
    import torch.nn as nn

    return nn


def _dave2() -> Any:
    nn = _nn()
    return nn.Sequential(
        nn.Conv2d(3, 24, 5, stride=2),
        nn.ELU(),
        nn.Conv2d(24, 36, 5, stride=2),
        nn.ELU(),
        nn.Conv2d(36, 48, 5, stride=2),
        nn.ELU(),
        nn.Conv2d(48, 64, 3),
        nn.ELU(),
        nn.Conv2d(64, 64, 3),
        nn.ELU(),
        nn.Dropout(0.5),
        nn.Flatten(),
        nn.Linear(64 * 3 * 5, 100),
        nn.ELU(),
        nn.Linear(100, 50),
        nn.ELU(),
        nn.Linear(50, 10),
        nn.ELU(),
        nn.Linear(10, 1),
        nn.Flatten(0),
    )


def _epoch() -> Any:
    nn = _nn()
    return nn.Sequential(
        nn.AvgPool2d(2),
        nn.Conv2d(3, 32, 3, padding=1),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Dropout(0.25),
        nn.Conv2d(32, 64, 3, padding=1),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Dropout(0.25),
        nn.Conv2d(64, 128, 3, padding=1),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Dropout(0.5),
        nn.Flatten(),
        nn.Linear(128 * 5 * 6, 1024),
        nn.ReLU(),
        nn.Dropout(0.5),
        nn.Linear(1024, 1),
        nn.Flatten(0),
    )


def _chauffeur_cnn() -> Any:
    nn = _nn()
    return nn.Sequential(
        nn.Conv2d(3, 16, 5, stride=2, padding=2),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(16, 20, 5, padding=2),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(20, 40, 3, padding=1),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(40, 60, 3, padding=1),
        nn.ReLU(),
        nn.Conv2d(60, 80, 2, padding=1),
        nn.ReLU(),
        nn.MaxPool2d(2),
        nn.Conv2d(80, 128, 2, padding=1),
        nn.ReLU(),
        nn.Dropout(0.5),
        nn.Flatten(),
        nn.LazyLinear(64),
        nn.ReLU(),
    )


def _chauffeur() -> Any:
    import torch

    nn = _nn()

    class Chauffeur(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.cnn = _chauffeur_cnn()
            self.gru = nn.GRU(64, 64, batch_first=True)
            self.head = nn.Linear(64, 1)

        def features(self, x: torch.Tensor) -> torch.Tensor:
            return self.cnn(x)

        def from_features(self, f: torch.Tensor) -> torch.Tensor:
            out, _ = self.gru(f)
            return self.head(out[:, -1]).squeeze(-1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            b, t = x.shape[:2]
            f = self.cnn(x.reshape(b * t, *x.shape[2:])).reshape(b, t, -1)
            return self.from_features(f)

    m = Chauffeur()
    m(torch.zeros(1, 1, 3, 84, 96))  # materialise the lazy layer
    return m


#: The network of every ADS model, by name (:data:`MODEL_NAMES`).
_BUILDERS = {"dave2": _dave2, "epoch": _epoch, "chauffeur": _chauffeur}


def build_model(name: str) -> Any:
    """A freshly initialised torch module for ``name`` (one of :data:`MODEL_NAMES`)."""
    if name not in _BUILDERS:
        raise TestbedError(f"unknown ADS model {name!r}; known: {', '.join(MODEL_NAMES)}")
    return _BUILDERS[name]()
