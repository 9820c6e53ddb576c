"""The learned risk signal: the probability, predicted by a small MLP
(:mod:`deepguard.monitors.risk_model`), that a misbehaviour starts within ``horizon`` steps,
from the recent window of the other vehicle signals.

Each step, :class:`RiskFeatures` steps the signals of :data:`RISK_INPUTS` on the step's
:class:`~deepguard.monitors.reference.MapReading` (the same stages as the ``cte``,
``drift_rate``, ``heading``, ``oscillation``, ``tlc`` and ``reference`` signals), transforms
their scores (``log1p`` of the unbounded ones) and summarises them by each input's last
value and, over each of the last ``windows`` (5 and 25 steps), its mean and maximum.
:class:`RiskSignal` (kind ``risk``) scores that vector with a trained
:class:`~deepguard.monitors.risk_model.RiskModel`: the score, in [0, 1], is the predicted
probability; wrap it in a ``SignalMonitor`` for bands (FAR-calibrated on
nominal drives like any signal) and verdicts. Novelty and the ADS's uncertainty are not inputs:
they come from the camera frame, which an ``OnReading`` signal does not see.

>>> f = RiskFeatures(windows=(3, 10))
>>> r = MapReading(0.5, 0.0, 10.0, 0.1, 0.02, 6.67, 0.0, 0.5, 0.0,
...                np.array([[0.0, 0.0], [40.0, 0.0]]))
>>> f.step(r).shape, f.names[:2], f.names[-1]
((35,), ('cte.last', 'drift_rate.last'), 'speed.max10')
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from .errors import ArtifactError, SignalError
from .reference import MapReading, ReferenceDisagreement  # noqa: F401 - MapReading: doctests
from .risk_model import RiskModel
from .vehicle import (
    CrossTrackError,
    DriftRate,
    HeadingError,
    SteeringOscillation,
    TimeToLineCrossing,
    _field,
)

__all__ = ["RISK_INPUTS", "RiskFeatures", "RiskSignal", "features_of"]

#: The per-step inputs of the risk model: the testbed signal names, then the speed (m/s / 10).
RISK_INPUTS = ("cte", "drift_rate", "heading", "oscillation", "tlc", "reference", "speed")
#: Inputs scored on ``log1p`` (unbounded, heavy-tailed: m, m/s, s⁻¹).
_LOG_INPUTS = frozenset({"cte", "drift_rate", "tlc"})


class RiskFeatures:
    """The windowed feature vector of each reading (module doc): ``step(reading)`` → array of
    ``len(names)`` = 7 × (1 + 2 · len(windows)) values; a reading some input cannot use raises
    :class:`~deepguard.monitors.errors.SignalInputError` and leaves the windows as they were."""

    def __init__(self, windows: Sequence[int] = (5, 25)) -> None:
        windows = tuple(windows)
        if not windows or any(
            isinstance(w, bool) or not isinstance(w, int) or w < 1 for w in windows
        ):
            raise SignalError(f"windows must be integers >= 1, got {windows!r}")
        self.windows = windows
        self._stages = (
            CrossTrackError(),
            DriftRate(),
            HeadingError(),
            SteeringOscillation(),
            TimeToLineCrossing(),
            ReferenceDisagreement(window=1),
        )
        self._log = [i for i, n in enumerate(RISK_INPUTS) if n in _LOG_INPUTS]
        self._ring = np.zeros((max(windows), len(RISK_INPUTS)))
        self._next = self._size = 0
        self._out = np.zeros(len(RISK_INPUTS) * (1 + 2 * len(windows)))

    @property
    def names(self) -> tuple[str, ...]:
        """``cte.last``, …, ``cte.mean5``, …, ``speed.max25``: the feature names, in order."""
        names = [f"{n}.last" for n in RISK_INPUTS]
        for w in self.windows:
            names += [f"{n}.{s}{w}" for s in ("mean", "max") for n in RISK_INPUTS]
        return tuple(names)

    def reset(self) -> None:
        """Start a new run."""
        for stage in self._stages:
            stage.reset()
        self._next = self._size = 0

    def step(self, reading: Any) -> np.ndarray:
        """The feature vector after ``reading``."""
        row = [stage.update(reading) for stage in self._stages]
        row.append(_field(reading, "speed") / 10.0)
        for i in self._log:
            row[i] = math.log1p(row[i])
        size, cap = self._size, len(self._ring)
        self._ring[self._next] = row
        self._next = (self._next + 1) % cap
        self._size = size = min(size + 1, cap)
        out = self._out
        out[: len(row)] = row
        at = len(row)
        for w in self.windows:
            n = min(w, size)
            idx = (self._next - 1 - np.arange(n)) % cap
            recent = self._ring[idx]
            out[at : at + len(row)] = recent.mean(axis=0)
            out[at + len(row) : at + 2 * len(row)] = recent.max(axis=0)
            at += 2 * len(row)
        return out.copy()


def features_of(readings: Sequence[Any], windows: Sequence[int] = (5, 25)) -> np.ndarray:
    """The feature vectors of a run's readings, from a fresh state (NaN rows where a reading
    could not be used): what :class:`RiskSignal` computes online.

    >>> r = MapReading(0.5, 0.0, 10.0, 0.1, 0.02, 6.67, 0.0, 0.5, 0.0,
    ...                np.array([[0.0, 0.0], [40.0, 0.0]]))
    >>> features_of([r, r._replace(x=math.nan)]).shape
    (2, 35)
    """
    from .errors import SignalInputError

    features = RiskFeatures(windows)
    out = np.full((len(readings), len(features.names)), math.nan)
    for i, reading in enumerate(readings):
        try:
            out[i] = features.step(reading)
        except SignalInputError:
            continue
    return out


class RiskSignal:
    """The ``risk`` stage: ``update(map_reading)`` → the probability the model predicts for
    the current window (in [0, 1]); ``raw`` the same. ``config()`` names the saved model
    (its folder and weights sha256), so a ``SignalMonitor`` of it saves and loads: the model
    must have been saved (or loaded) first.

    >>> rng = np.random.default_rng(0)
    >>> from deepguard.monitors.risk_model import RiskTrainingConfig, train_risk_model
    >>> x = rng.normal(size=(300, 35)); y = x[:, 0] > 1.0
    >>> model = train_risk_model(x, y, RiskTrainingConfig(epochs=2, hidden=4),
    ...                          feature_names=RiskFeatures().names)
    >>> stage = RiskSignal(model)
    >>> r = MapReading(0.5, 0.0, 10.0, 0.1, 0.02, 6.67, 0.0, 0.5, 0.0,
    ...                np.array([[0.0, 0.0], [40.0, 0.0]]))
    >>> 0.0 <= stage.update(r) <= 1.0
    True
    """

    kind: ClassVar[str] = "risk"

    def __init__(self, model: RiskModel) -> None:
        if not (hasattr(model, "predict") and hasattr(model, "meta")):
            raise SignalError(f"a RiskSignal needs a RiskModel, got {type(model).__name__}")
        self.model = model
        self.features = RiskFeatures(model.meta.training.windows)
        if self.features.names != model.features:
            raise SignalError("the risk model was trained on other features than RiskFeatures")
        self.raw = math.nan

    def reset(self) -> None:
        """Start a new run."""
        self.features.reset()
        self.raw = math.nan

    def update(self, reading: Any) -> float:
        """Score of one reading."""
        self.raw = float(self.model.predict(self.features.step(reading)[None, :])[0])
        return self.raw

    def config(self) -> dict[str, Any]:
        """The saved model's folder and weights sha256."""
        if self.model.path is None:
            raise SignalError("save the risk model (RiskModel.save) before the signal")
        return {"model": str(self.model.path), "weights_sha256": self.model.meta.weights_sha256}

    @classmethod
    def from_config(cls, config: dict[str, Any], **resources: Any) -> RiskSignal:
        """Rebuild a saved stage: its model loaded (and checked) from the recorded folder, or
        from ``model_dir=`` when it moved; a model of other weights is refused."""
        folder = Path(resources.get("model_dir") or config["model"])
        model = RiskModel.load(folder)
        if model.meta.weights_sha256 != config["weights_sha256"]:
            raise ArtifactError(f"{folder}: another risk model than the signal was saved with")
        return cls(model)
