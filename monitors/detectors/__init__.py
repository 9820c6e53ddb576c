"""The detector zoo: autoencoders trained on nominal frames, PyOD-shaped.

``make_detector(name, **options)`` creates one of ``sae, dae, denoising, vae, cae, lstm``
(:data:`DETECTORS`). All share one API (:class:`Detector`, in ``base``): ``fit(frames) ->
self``, ``decision_function(frames)`` (per-frame reconstruction error, paper eq. 5: the mean over
C·H·W of the squared difference between the preprocessed frame, scaled to [0, 1], and its
reconstruction), ``threshold_`` (Gamma θ at ``far`` fitted on held-out validation errors, paper
eq. 6), ``predict(frames) -> 0/1`` and ``stream()`` for online scoring.

Each architecture lives in a module of its own and fills in the base class's hooks (network,
loss, reconstruction); layer sizes (D = C·H·W of the preprocessed frame, 3·42·48 = 6048 by
default) follow the SelfOracle zoo, with widths reduced so that one frame costs at most a few MB
of weights:

- ``sae`` (:mod:`.sae`): D → 256 (ReLU) → D (sigmoid): one hidden layer.
- ``dae`` (:mod:`.dae`): D → 256 → 128 → 64 → 32 → 64 → 128 → 256 → D (ReLU, sigmoid output).
- ``denoising`` (:mod:`.denoising`): the ``dae`` layers, trained to reconstruct clean frames
  from frames with Gaussian noise (``noise_std``, default 0.1) added.
- ``vae`` (:mod:`.vae`): D → 256 (ReLU) → μ, log σ² (latent 16) → 256 (ReLU) → D (sigmoid);
  loss = eq. 5 MSE + ``beta``·KL/D (``beta=0`` drops the KL term, as SelfOracle); scoring uses
  the mean μ (no sampling), so scores are deterministic.
- ``cae`` (:mod:`.cae`): conv 3→32→16→8 (3×3, stride 2, ReLU), decoder mirrored with 3×3
  stride-2 transposed convs 8→16→32→3 back to the exact stage sizes, sigmoid output.
- ``lstm`` (:mod:`.lstm`): sequence autoencoder over windows of ``window`` frames (default 5):
  each frame D → 128 (ReLU), LSTM encoder (hidden 64), the last state repeated ``window`` times
  into an LSTM decoder (hidden 64), then 64 → D (sigmoid). The error of frame t is eq. 5 for the
  last frame of the window ending at t (earlier frames padded by repeating the first frame).

Training (:mod:`.training`) is seeded and deterministic on the CPU (Adam, shuffled mini-batches
drawn from a seeded generator), shows a tqdm bar, early-stops on held-out frames (``patience``
epochs) and restores the best epoch. Without groups the last ``val_fraction`` of the frames (in
recording order) are held out for early stopping and calibration. With ``fit(frames,
groups=tracks)`` the default ``val_split="crossfit"`` calibrates on *cross-track* errors: the
tracks are dealt into ``cv_folds`` folds, a model trained on the other folds scores every frame
of each fold (early stopping on that fold), and the Gamma is fitted to these out-of-fold errors
of every frame of every track (what an unseen track looks like); fold models get the same
optimiser-step budget as the returned model, which is then trained on all frames for the folds'
mean best step count.

Names are imported lazily (PEP 562): :mod:`.registry` (the names) loads without torch.

>>> import numpy as np, torch
>>> from deepguard.monitors import make_detector
>>> _ = torch.set_num_threads(1)
>>> frames = np.random.default_rng(0).integers(0, 255, (200, 24, 24, 3), dtype=np.uint8)
>>> det = make_detector("sae", input_shape=(24, 24, 3), crop=(0, 0, 0, 0), resize=(12, 12),
...                     epochs=2, val_fraction=0.2, progress=False).fit(frames)
>>> det.decision_function(frames[:3]).shape, det.predict(frames[:3]).dtype
((3,), dtype('int64'))
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_EXPORTS: dict[str, str] = {
    "Detector": "base",
    "ErrorStream": "stream",
    "ConvAutoencoder": "cae",
    "DetectorConfig": "config",
    "DetectorMeta": "config",
    "TrainingSummary": "config",
    "DeepAutoencoder": "dae",
    "DenoisingAutoencoder": "denoising",
    "make_detector": "factory",
    "LSTMAutoencoder": "lstm",
    "DETECTORS": "registry",
    "DetectorName": "registry",
    "detector_class": "registry",
    "SimpleAutoencoder": "sae",
    "VariationalAutoencoder": "vae",
}

__all__ = [
    "DETECTORS",
    "ConvAutoencoder",
    "DeepAutoencoder",
    "DenoisingAutoencoder",
    "Detector",
    "DetectorConfig",
    "DetectorMeta",
    "DetectorName",
    "ErrorStream",
    "LSTMAutoencoder",
    "SimpleAutoencoder",
    "TrainingSummary",
    "VariationalAutoencoder",
    "detector_class",
    "make_detector",
]

if TYPE_CHECKING:  # pragma: no cover
    from .base import Detector
    from .cae import ConvAutoencoder
    from .config import DetectorConfig, DetectorMeta, TrainingSummary
    from .dae import DeepAutoencoder
    from .denoising import DenoisingAutoencoder
    from .factory import make_detector
    from .lstm import LSTMAutoencoder
    from .registry import DETECTORS, DetectorName, detector_class
    from .sae import SimpleAutoencoder
    from .stream import ErrorStream
    from .vae import VariationalAutoencoder


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))
