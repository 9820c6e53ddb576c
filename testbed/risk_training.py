"""Training data and leave-one-anomaly-out training of the learned ``risk`` signal.

A run's per-step features are the scores of the signals the risk model reads
(:data:`~deepguard.monitors.risk.RISK_INPUTS`: ``cte``, ``drift_rate``, ``heading``,
``oscillation``, ``tlc``, ``reference``), computed from the run's map readings
(:func:`~.reference_readings.map_readings_of`: the recorded run replayed on its track) by the
same stages the online :class:`~deepguard.monitors.risk.RiskSignal` steps; its labels say
whether a misbehaviour starts within the next ``horizon`` steps.

:func:`train_risk_models` is the campaign's entry point: for each held-out anomaly kind, one
model trained on the runs of the *other* kinds and the nominal runs (never on a run of the
held-out kind). The runs come from anywhere: the campaign's recorded unguarded logs, or
:func:`drive_runs` (unguarded :func:`~.loop.drive` runs, each cached as a CSV log).

>>> spec = RunSpec(track=600, kind="fog", intensity=0.75)
>>> spec.key, RunSpec(track=600).key
('fog@0.75/track600', 'nominal/track600')
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .errors import TestbedError

#: A recorded run for training: its anomaly kind (``None``: nominal) and its log columns.
LabelledLog = tuple[str | None, Mapping[str, np.ndarray]]


class RunSpec(BaseModel):
    """One unguarded run: track, anomaly kind (``None``: nominal) and the ramp's final
    intensity, length and ramp (the campaign's defaults: full intensity at step 400)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    track: int
    kind: str | None = None
    intensity: float = Field(1.0, gt=0, le=1)
    steps: int = Field(700, ge=1)
    ramp_start: int = Field(100, ge=0)
    ramp_steps: int = Field(300, ge=1)

    @property
    def key(self) -> str:
        """``fog@0.75/track600`` (``nominal/track600``)."""
        what = "nominal" if self.kind is None else f"{self.kind}@{self.intensity:g}"
        return f"{what}/track{self.track}"


def drive_runs(
    driver: Any,
    specs: Sequence[RunSpec],
    folder: Path,
    *,
    save_frames: bool = False,
    spec: str = "deepguard-calibrated",
    progress: Callable[[str], None] | None = None,
) -> dict[str, dict[str, np.ndarray]]:
    """The logs of unguarded runs of ``driver`` (an :class:`~.models.ADSDriver`), by
    :attr:`RunSpec.key`: each driven once into ``folder/<key>/run.csv`` (with its frames when
    ``save_frames``), then read from there. ``spec`` is the shipped spec whose requirements
    judge misbehaviours."""
    from .anomalies import AnomalyConfig, Ramp
    from .loop import DriveConfig, drive
    from .recording import read_run

    logs = {}
    for run in specs:
        log = folder / run.key / "run.csv"
        done = log.is_file() and (not save_frames or log.with_suffix(".frames.npz").is_file())
        if not done:
            ramp = Ramp(start=run.ramp_start, duration=run.ramp_steps, hi=run.intensity)
            anomaly = AnomalyConfig(
                kind=run.kind or "none", ramp=ramp if run.kind else Ramp(), seed=run.track
            )
            config = DriveConfig(
                model=driver.name,
                track=run.track,
                steps=run.steps,
                anomaly=anomaly,
                spec=spec,
                save_frames=save_frames,
            )
            partial = log.with_name("partial.csv")
            drive(config, driver, log=partial)
            if save_frames:
                partial.with_suffix(".frames.npz").replace(log.with_suffix(".frames.npz"))
            partial.replace(log)
            if progress is not None:
                progress(run.key)
        logs[run.key] = read_run(log)
    return logs


def kind_of_key(key: str) -> str | None:
    """The anomaly kind of a run key (``None``: nominal).

    >>> kind_of_key("rain@1/track3"), kind_of_key("nominal/track3")
    ('rain', None)
    """
    head = key.split("/", 1)[0]
    return None if head == "nominal" else head.split("@", 1)[0]


def misbehaviour_flags(log: Mapping[str, np.ndarray]) -> np.ndarray:
    """Per step: whether a misbehaviour starts at it (the log's ``misbehaviour`` column).

    >>> misbehaviour_flags({"misbehaviour": np.array([0, 1, 0])}).tolist()
    [False, True, False]
    """
    return np.asarray(log["misbehaviour"], dtype=np.int64).astype(bool)


def risk_labels(flags: np.ndarray, horizon: int) -> np.ndarray:
    """Per step t: whether a misbehaviour starts in steps t+1 … t+``horizon`` (what the risk
    model predicts).

    >>> risk_labels(np.array([0, 0, 0, 1, 0], bool), horizon=2).tolist()
    [False, True, True, False, False]
    """
    flags = np.asarray(flags, dtype=bool)
    n = len(flags)
    onsets = np.flatnonzero(flags)
    labels = np.zeros(n, dtype=bool)
    for onset in onsets:
        labels[max(0, onset - horizon) : onset] = True
    return labels


def effects_of(kind: str | None) -> frozenset[str]:
    """The effects of an anomaly kind (``rain+fog`` → rain, fog; nominal: none).

    >>> sorted(effects_of("rain+fog")), effects_of(None)
    (['fog', 'rain'], frozenset())
    """
    return frozenset() if kind in (None, "none") else frozenset(kind.split("+"))


def loao_keys(runs: Mapping[str, LabelledLog], held_out: str) -> list[str]:
    """The runs a model for held-out kind ``held_out`` may train on: the nominal runs and
    those of kinds sharing no effect with it (``rain+fog`` is held out with ``fog``).

    >>> runs = {"a": ("fog", {}), "b": ("rain", {}), "c": (None, {}), "d": ("rain+fog", {})}
    >>> loao_keys(runs, "fog")
    ['b', 'c']
    """
    banned = effects_of(held_out)
    return [k for k, (kind, _) in runs.items() if not effects_of(kind) & banned]


def run_dataset(log: Mapping[str, np.ndarray], config: Any) -> tuple[np.ndarray, np.ndarray]:
    """(features, labels) of one recorded run: the risk features of its map readings
    (:func:`~deepguard.monitors.risk.features_of`, windows ``config.windows``) and whether a
    misbehaviour starts within ``config.horizon`` steps; rows with a faulted reading dropped."""
    from deepguard.monitors.risk import features_of

    from .reference_readings import map_readings_of

    x = features_of(map_readings_of(log), config.windows)
    y = risk_labels(misbehaviour_flags(log), config.horizon)
    keep = np.isfinite(x).all(axis=1)
    return x[keep], y[keep]


def train_risk_models(
    config: Any,
    runs: Mapping[str, LabelledLog],
    held_out_kinds: Sequence[str],
    *,
    folder: Path | None = None,
) -> dict[str, Any]:
    """One :class:`~deepguard.monitors.risk_model.RiskModel` per held-out anomaly kind
    (leave-one-anomaly-out): the model for ``k`` is trained on :func:`loao_keys` of ``runs``
    (run key → (anomaly kind or ``None``, log columns): e.g. a campaign's unguarded recorded
    logs on its *training* tracks), never on a run of kind ``k``. ``config`` is a
    :class:`~deepguard.monitors.risk_model.RiskTrainingConfig`. With ``folder``, each model is
    saved as ``folder/<kind>/`` (``risk.json`` + ``weights.pt``) and returned as loaded back,
    integrity-checked. :class:`TestbedError` when a split has no positive (no failing run).
    """
    from deepguard.monitors.risk import RiskFeatures
    from deepguard.monitors.risk_model import RiskModel, train_risk_model

    data = {key: run_dataset(log, config) for key, (_, log) in runs.items()}
    names = RiskFeatures(config.windows).names
    models: dict[str, Any] = {}
    for held_out in held_out_kinds:
        keys = loao_keys(runs, held_out)
        if not keys:
            raise TestbedError(f"risk model without {held_out}: no run left to train on")
        x = np.concatenate([data[k][0] for k in keys])
        y = np.concatenate([data[k][1] for k in keys])
        if not y.any():
            raise TestbedError(f"risk model without {held_out}: no misbehaviour in its runs")
        kinds = sorted({str(runs[k][0]) for k in keys})
        trained_on = {"held_out": held_out, "runs": len(keys), "kinds": kinds}
        model = train_risk_model(x, y, config, feature_names=names, trained_on=trained_on)
        if folder is not None:
            model.save(folder / held_out)
            model = RiskModel.load(folder / held_out)
        models[held_out] = model
    return models
