"""The learned risk model: a small torch MLP over windowed signal features that predicts "a
misbehaviour starts within ``horizon`` steps", trained here and saved as an integrity-checked
artifact (``risk.json`` + ``weights.pt``, both hashed as :mod:`deepguard.monitors.artifact`
hashes a monitor: the weights' sha256 and the sha256 of the canonical metadata JSON).

Inference runs in numpy on the trained weights (float64): a forward of one window costs a few
microseconds, and the online stage and the offline scores are the same function.

>>> rng = np.random.default_rng(0)
>>> x = rng.normal(size=(400, 3)); y = x[:, 0] > 1.0
>>> model = train_risk_model(x, y, RiskTrainingConfig(epochs=30, hidden=8, batch=64),
...                          feature_names=("a", "b", "c"))
>>> p = model.predict(np.array([[3.0, 0.0, 0.0], [-3.0, 0.0, 0.0]]))
>>> bool(p[0] > 0.5 > p[1]), bool(((0 <= p) & (p <= 1)).all())
(True, True)
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from .errors import ArtifactError, SignalError, one_line

__all__ = ["RISK_FILE", "RiskMeta", "RiskModel", "RiskTrainingConfig", "train_risk_model"]

RISK_FILE = "risk.json"
WEIGHTS_FILE = "weights.pt"
FORMAT_VERSION = 1


class RiskTrainingConfig(BaseModel):
    """How a risk model is trained: the feature ``windows`` and the label ``horizon`` (steps),
    the MLP's width (0: logistic regression), and the optimiser's budget (Adam on seeded
    mini-batches)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    windows: tuple[Annotated[int, Field(ge=1)], ...] = Field(
        (5, 25), min_length=1, description="the feature windows (steps of signal history)"
    )
    horizon: int = Field(125, ge=1, description="predict a misbehaviour within this many steps")
    hidden: int = Field(8, ge=0, le=1024, description="0: logistic regression")
    epochs: int = Field(20, ge=1, le=10_000)
    batch: int = Field(512, ge=1)
    lr: float = Field(3e-3, gt=0, lt=1)
    weight_decay: float = Field(1e-2, ge=0, lt=1)
    max_pos_weight: float = Field(20.0, ge=1)
    seed: int = 0


class RiskMeta(BaseModel):
    """``risk.json``: what the model reads, how it was trained and on what, and both hashes."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["deepguard-risk"] = "deepguard-risk"
    format_version: int = FORMAT_VERSION
    features: tuple[str, ...]
    mean: tuple[float, ...]
    std: tuple[float, ...]
    training: RiskTrainingConfig
    trained_on: dict[str, Any] = {}
    weights_file: str = WEIGHTS_FILE
    weights_sha256: str = ""
    metadata_sha256: str = ""


def _net(inputs: int, hidden: int) -> Any:
    """The MLP: two hidden ReLU layers of ``hidden`` units (0: a logistic regression)."""
    from torch import nn

    if hidden == 0:
        return nn.Sequential(nn.Linear(inputs, 1))
    return nn.Sequential(
        nn.Linear(inputs, hidden),
        nn.ReLU(),
        nn.Linear(hidden, hidden),
        nn.ReLU(),
        nn.Linear(hidden, 1),
    )


class RiskModel:
    """A trained risk MLP with its feature standardisation (:class:`RiskMeta`).
    ``predict(x)`` gives the probability per row of ``x`` (features in ``meta.features``
    order); ``save``/``load`` keep it as an integrity-checked folder."""

    def __init__(self, net: Any, meta: RiskMeta) -> None:
        self.net, self.meta = net.eval(), meta
        self.path: Path | None = None
        layers = [m for m in net if hasattr(m, "weight")]
        self._layers = [
            (m.weight.detach().double().numpy().T.copy(), m.bias.detach().double().numpy().copy())
            for m in layers
        ]
        # the standardisation folded into the first layer: (x - mean) / std @ W = x @ W' + c
        scale = 1.0 / np.asarray(meta.std, dtype=np.float64)
        w, b = self._layers[0]
        self._layers[0] = (w * scale[:, None], b - (np.asarray(meta.mean) * scale) @ w)

    @property
    def features(self) -> tuple[str, ...]:
        """The feature names, in input order."""
        return self.meta.features

    def predict(self, x: np.ndarray) -> np.ndarray:
        """Probabilities in [0, 1] of the rows of ``x`` (n, features) (one row: shape (n,))."""
        h = np.asarray(x, dtype=np.float64)
        last = len(self._layers) - 1
        for i, (w, b) in enumerate(self._layers):
            h = h @ w + b
            if i < last:
                h = np.maximum(h, 0.0)
        z = np.clip(h[..., 0], -60.0, 60.0)
        return 1.0 / (1.0 + np.exp(-z))

    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``weights.pt`` and ``risk.json`` (both hashes filled in); returns the folder."""
        import torch

        from .artifact import file_sha256, metadata_digest

        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        torch.save(self.net.state_dict(), out / WEIGHTS_FILE)
        meta = self.meta.model_copy(update={"weights_sha256": file_sha256(out / WEIGHTS_FILE)})
        raw = json.loads(meta.model_dump_json())
        raw["metadata_sha256"] = metadata_digest(raw)
        (out / RISK_FILE).write_text(json.dumps(raw, indent=2) + "\n")
        self.meta = RiskMeta.model_validate(raw)
        self.path = out.resolve()
        return out

    @classmethod
    def load(cls, directory: str | os.PathLike[str]) -> RiskModel:
        """Load a saved model; :class:`ArtifactError` for a missing, edited or corrupted file.

        >>> RiskModel.load("/nonexistent")  # doctest: +IGNORE_EXCEPTION_DETAIL
        Traceback (most recent call last):
        ...
        deepguard.monitors.errors.ArtifactError: no risk.json in /nonexistent
        """
        import torch

        from .artifact import file_sha256, metadata_digest

        folder = Path(directory)
        path = folder / RISK_FILE
        if not path.is_file():
            raise ArtifactError(f"no {RISK_FILE} in {folder}")
        try:
            raw = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError, OSError) as exc:
            raise ArtifactError(f"{path}: invalid risk metadata: {exc!s:.200}") from None
        if not isinstance(raw, dict) or metadata_digest(raw) != raw.get("metadata_sha256"):
            raise ArtifactError(f"{path}: metadata sha256 does not match: the file was edited")
        try:
            meta = RiskMeta.model_validate(raw)
        except ValidationError as exc:
            raise ArtifactError(f"{path}: invalid risk metadata: {one_line(exc)}") from None
        weights = folder / meta.weights_file
        if meta.weights_file != WEIGHTS_FILE or not weights.is_file():
            raise ArtifactError(f"{folder}: no {WEIGHTS_FILE}")
        if file_sha256(weights) != meta.weights_sha256:
            raise ArtifactError(
                f"{weights}: sha256 does not match risk.json: corrupted or replaced"
            )
        net = _net(len(meta.features), meta.training.hidden)
        try:
            net.load_state_dict(torch.load(weights, map_location="cpu", weights_only=True))
        except (RuntimeError, ValueError, OSError) as exc:
            raise ArtifactError(f"{weights}: weights do not fit: {exc!s:.200}") from None
        model = cls(net, meta)
        model.path = folder.resolve()
        return model


def train_risk_model(
    x: np.ndarray,
    y: np.ndarray,
    config: RiskTrainingConfig | None = None,
    *,
    feature_names: tuple[str, ...],
    trained_on: dict[str, Any] | None = None,
) -> RiskModel:
    """A :class:`RiskModel` fitted to features ``x`` (n, d) and labels ``y`` (n,): binary
    cross-entropy with positives weighted by the class ratio (capped at
    ``max_pos_weight``), Adam, ``epochs`` passes in seeded mini-batches, one torch thread's
    worth of work (seconds for 10⁵ rows). ``trained_on`` is recorded in ``risk.json``."""
    import torch

    config = config or RiskTrainingConfig()
    x = np.asarray(x, dtype=np.float64)
    y = np.asarray(y, dtype=bool)
    if x.ndim != 2 or len(x) != len(y) or x.shape[1] != len(feature_names):
        raise SignalError(f"features {x.shape} do not match labels {y.shape} / names")
    if not np.isfinite(x).all():
        raise SignalError("risk training features must be finite (drop faulted steps)")
    positives = int(y.sum())
    if positives == 0 or positives == len(y):
        raise SignalError(f"risk training needs both classes, got {positives} of {len(y)}")
    mean, std = x.mean(axis=0), x.std(axis=0)
    std = np.where(std > 1e-9, std, 1.0)
    gen = torch.Generator().manual_seed(config.seed)
    torch.manual_seed(config.seed)
    net = _net(x.shape[1], config.hidden)
    xs = torch.from_numpy(((x - mean) / std).astype(np.float32))
    ys = torch.from_numpy(y.astype(np.float32))
    weight = min(config.max_pos_weight, (len(y) - positives) / positives)
    loss_fn = torch.nn.BCEWithLogitsLoss(pos_weight=torch.tensor(weight))
    opt = torch.optim.Adam(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    net.train()
    for _ in range(config.epochs):
        order = torch.randperm(len(xs), generator=gen)
        for start in range(0, len(xs), config.batch):
            idx = order[start : start + config.batch]
            opt.zero_grad()
            loss = loss_fn(net(xs[idx])[:, 0], ys[idx])
            loss.backward()
            opt.step()
    summary = {"rows": len(y), "positives": positives, "pos_weight": round(weight, 3)}
    meta = RiskMeta(
        features=tuple(feature_names),
        mean=tuple(float(v) for v in mean),
        std=tuple(float(v) for v in std),
        training=config,
        trained_on={**summary, **(trained_on or {})},
    )
    return RiskModel(net, meta)
