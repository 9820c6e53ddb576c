"""DeepRoad-style online input validation, the paper's second baseline.

DeepRoad validates an input by embedding it, reducing the embedding with PCA (fitted on the
training images) and measuring the mean distance to the nearest training points: far from every
training image = invalid. SelfOracle's rebuild embeds with VGG19, whose weights cannot be fetched
here, so this one embeds with **down-sampled pixels**: the frame without CarRacing's indicator
bar, area-averaged to 24×24×3 and scaled to [0, 1] (1,728 features). PCA keeps 50 components;
the score is the mean Euclidean distance to the 5 nearest training embeddings. The threshold is
calibrated like the autoencoders' (Gamma fit of held-out nominal scores, θ = F⁻¹(1 − FAR)).

Same PyOD-shaped API as the autoencoder zoo: ``fit`` → self, ``decision_function``,
``threshold_``, ``predict``.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> nominal = rng.integers(90, 110, (300, 96, 96, 3), dtype=np.uint8)
>>> v = DeepRoadValidator(components=5).fit(nominal)
>>> bright = np.full((3, 96, 96, 3), 250, np.uint8)
>>> bool(v.decision_function(bright).min() > v.threshold_)
True
"""

from __future__ import annotations

from typing import Any

import numpy as np

from deepguard.specs import DeepGuardError

CROP_BOTTOM = 12  # CarRacing's indicator bar
SIDE = 24
#: The embedding in words (results files record it: it differs from the paper's VGG19).
FEATURES = (
    "down-sampled pixels 24x24x3 + PCA(50) + mean distance to 5-NN (VGG19 cannot be fetched here)"
)


def embed(frames: np.ndarray, side: int = SIDE, crop_bottom: int = CROP_BOTTOM) -> np.ndarray:
    """Down-sampled pixel embedding of uint8 ``(N, H, W, C)`` frames → ``(N, side*side*C)``.

    >>> embed(np.zeros((2, 96, 96, 3), np.uint8)).shape
    (2, 1728)
    """
    x = np.asarray(frames)
    if x.ndim != 4:
        raise DeepGuardError(f"expected (N, H, W, C) frames, got shape {x.shape}")
    if crop_bottom:
        x = x[:, :-crop_bottom]
    n, h, w, c = x.shape
    fh, fw = h // side, w // side
    x = x[:, : fh * side, : fw * side].astype(np.float32) / 255.0
    x = x.reshape(n, side, fh, side, fw, c).mean(axis=(2, 4))
    return x.reshape(n, -1)


class DeepRoadValidator:
    """Pixel embedding + PCA + mean distance to the k nearest training points."""

    name = "deeproad"

    def __init__(
        self,
        components: int = 50,
        neighbours: int = 5,
        far: float = 0.05,
        calibration_share: float = 0.2,
        seed: int = 0,
    ) -> None:
        self.components = components
        self.neighbours = neighbours
        self.far = far
        self.calibration_share = calibration_share
        self.seed = seed
        self.pca_: Any = None
        self.index_: Any = None
        self.threshold_: float | None = None
        self.calibration_: Any = None
        self.val_errors_: np.ndarray | None = None

    def fit(self, frames: np.ndarray, groups: np.ndarray | None = None) -> DeepRoadValidator:
        """Fit PCA and the neighbour index on most frames; calibrate θ on the rest (the tail
        of every group when ``groups`` — e.g. tracks — is given, else the tail)."""
        from sklearn.decomposition import PCA
        from sklearn.neighbors import NearestNeighbors

        from deepguard.monitors import calibrate

        x = embed(frames)
        n = len(x)
        held = np.zeros(n, bool)
        if groups is not None:
            groups = np.asarray(groups)
            for g in np.unique(groups):
                idx = np.flatnonzero(groups == g)
                held[idx[int(len(idx) * (1 - self.calibration_share)) :]] = True
        else:
            held[int(n * (1 - self.calibration_share)) :] = True
        train, val = x[~held], x[held]
        k = min(self.components, len(train) - 1, train.shape[1])
        self.pca_ = PCA(n_components=k, random_state=self.seed).fit(train)
        self.index_ = NearestNeighbors(n_neighbors=min(self.neighbours, len(train))).fit(
            self.pca_.transform(train)
        )
        self.val_errors_ = self._score(val)
        self.calibration_ = calibrate(self.val_errors_, far=self.far)
        self.threshold_ = float(self.calibration_.threshold(self.far))
        return self

    def _score(self, embedded: np.ndarray) -> np.ndarray:
        distances, _ = self.index_.kneighbors(self.pca_.transform(embedded))
        return distances.mean(axis=1)

    def decision_function(self, frames: np.ndarray) -> np.ndarray:
        """Per-frame validation score (higher = further from the training data)."""
        if self.pca_ is None:
            raise DeepGuardError("fit the validator first")
        return self._score(embed(frames))

    def predict(self, frames: np.ndarray) -> np.ndarray:
        """1 where the frame is rejected as invalid, 0 otherwise."""
        return (self.decision_function(frames) > self.threshold_).astype(np.int64)
