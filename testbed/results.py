"""What a campaign measured, typed: :class:`CampaignResults` IS ``results.json`` (its JSON form
is the file, and loading the file validates it), with one row model per table.

A rate that is undefined (0/0: no misbehaviour to predict, no nominal kilometre) is ``None``,
written as ``null``; a NaN given to a row becomes ``None`` too, so that a results object built in
memory and one read back from its file are equal.

>>> row = PredictionRow(approach="DeepGuard", ads="dave2", detector="vae", threshold=0.01,
...                     auc_prc=1.0, tp=4, fp=0, tn=2, fn=0, tpr=1.0, fpr=0.0, f1=1.0,
...                     precision=float("nan"), auc_prc_frames=0.9)
>>> row.precision is None, '"precision":null' in row.model_dump_json()
(True, True)
"""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, BeforeValidator, ConfigDict

from .config import CampaignConfig
from .deeproad import FEATURES as DEEPROAD_FEATURES
from .metrics import WindowProtocol
from .names import ModelName

#: The approaches of Table 4, scored side by side on the same recorded frames.
Approach = Literal["DeepGuard", "SelfOracle", "DeepRoad"]

#: The packages whose versions a results file records.
VERSIONED = ("deepguard-rt", "torch", "gymnasium", "numpy", "statsmodels", "scikit-learn")


def _finite_or_none(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


#: A measured value that may be undefined: NaN and ±inf become ``None`` (``null`` in JSON).
Rate = Annotated[float | None, BeforeValidator(_finite_or_none)]


class _Row(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class PredictionRow(_Row):
    """Table 4: one approach on one ADS × detector, window protocol at θ(FAR)."""

    approach: Approach
    ads: ModelName
    detector: str
    threshold: float
    auc_prc: Rate
    tp: int
    fp: int
    tn: int
    fn: int
    tpr: Rate
    fpr: Rate
    f1: Rate
    precision: Rate
    auc_prc_frames: Rate


class TTMRow(_Row):
    """AUC-PRC and TPR when the anomaly window ends ``ttm_seconds`` before the misbehaviour."""

    approach: Approach
    ads: ModelName
    detector: str
    ttm_seconds: float
    auc_prc: Rate
    tpr: Rate


class PreventionRow(_Row):
    """Table 5: one ADS guarded by one detector's monitor against the same runs unguarded."""

    ads: ModelName
    detector: str
    misbehaviours: int
    predicted_pct: Rate
    prevented_pct: Rate
    prevented_on_road_pct: Rate
    prevented_by_handover_pct: Rate
    not_prevented_pct: Rate
    nominal_interventions_per_km: Rate
    nominal_km: float
    needless_edit_pct: Rate
    edits_without_cause: int


class OutcomeRow(_Row):
    """DeepGuard's highest score in the unguarded runs of one anomaly, by outcome (medians)."""

    ads: ModelName
    detector: str
    anomaly: str
    runs: int
    misbehaved: int
    survived_max: Rate
    misbehaved_max_before: Rate
    survived_above_top_band: int
    top_band: float


class Meta(_Row):
    """How the results were made: the campaign's tracks, anomalies and protocol, the time this
    invocation took, the machine and the package versions."""

    campaign: str
    train_tracks: tuple[int, ...]
    test_tracks: tuple[int, ...]
    anomalies: tuple[str, ...]
    fps: float
    threshold_far: float
    protocol: WindowProtocol
    seconds: float
    machine: str
    versions: dict[str, str]
    deeproad_features: str


class CampaignResults(_Row):
    """Everything ``results.json`` holds; :meth:`write` and :meth:`read` are the file."""

    table4: tuple[PredictionRow, ...]
    table5: tuple[PreventionRow, ...]
    ttm: tuple[TTMRow, ...]
    score_by_outcome: tuple[OutcomeRow, ...]
    meta: Meta

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the results as JSON to ``path``; returns it."""
        path = Path(path)
        path.write_text(self.model_dump_json(indent=1))
        return path

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> CampaignResults:
        """Load and validate a ``results.json`` (a pydantic ``ValidationError`` names what is
        missing or wrong)."""
        return cls.model_validate_json(Path(path).read_text(encoding="utf-8"))


def campaign_meta(cfg: CampaignConfig, seconds: float) -> Meta:
    """The :class:`Meta` of a campaign ``cfg`` that took ``seconds``.

    >>> meta = campaign_meta(CampaignConfig(name="mini"), 1.5)
    >>> meta.campaign, meta.anomalies, meta.fps
    ('mini', ('fog@1', 'rain@1', 'snow@1', 'night@1'), 50.0)
    """
    from importlib.metadata import PackageNotFoundError, version

    def installed(name: str) -> str:
        try:
            return version(name)
        except PackageNotFoundError:
            return "?"

    return Meta(
        campaign=cfg.name,
        train_tracks=cfg.train_tracks,
        test_tracks=cfg.test_tracks,
        anomalies=tuple(a.label for a in cfg.anomalies),
        fps=cfg.protocol.fps,
        threshold_far=cfg.threshold_far,
        protocol=cfg.protocol,
        seconds=seconds,
        machine=f"{platform.machine()}, {os.cpu_count()} CPUs",
        versions={n: installed(n) for n in VERSIONED},
        deeproad_features=DEEPROAD_FEATURES,
    )
