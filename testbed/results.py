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

An approach is an open label (the paper's baselines, a single signal, or a guard spec):

>>> SurvivalRow(approach="guard:deepguard-aware", ads="dave2", detector="", anomaly="all",
...             threshold=0.5, auc_prc=0.8, precision=0.5, tpr=1.0, fpr=0.1, tp=2, fp=2,
...             tn=18, fn=0, failing_runs=2, survivor_runs=3, nominal_runs=1).approach
'guard:deepguard-aware'
"""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, BeforeValidator, ConfigDict, StringConstraints, model_validator

from .config import CampaignConfig
from .deeproad import FEATURES as DEEPROAD_FEATURES
from .metrics import WindowProtocol
from .names import ModelName

#: The paper's approaches of Table 4, scored side by side on the same recorded frames.
PAPER_APPROACHES: tuple[str, ...] = ("DeepGuard", "SelfOracle", "DeepRoad")

#: Who made a prediction row: one of :data:`PAPER_APPROACHES`, a single signal (``"cte"``,
#: ``"drift_rate"``, ``"tlc"``, ``"heading"``,
#: ``"oscillation"``, ``"uncertainty"``, ...) or a guard spec (``"guard:<spec name>"``).
Approach = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_:.+-]+$")]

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


class SurvivalRow(_Row):
    """Survival-aware prediction: one approach on one ADS × detector (``""``: none) and one
    anomaly (``"all"`` or a label such as ``"fog@1"``). Positives: the anomaly windows before
    the misbehaviours of the failing runs; negatives: the normal windows of the nominal runs
    *and* of the anomalous runs the ADS survived. ``first_onset_*``: the same with only the
    first misbehaviour of each failing run as a positive (a run restarts after a misbehaviour
    and may fail again, and repeated failures would otherwise dominate)."""

    approach: Approach
    ads: ModelName
    detector: str
    anomaly: str
    threshold: float
    auc_prc: Rate
    precision: Rate
    tpr: Rate
    fpr: Rate
    tp: int
    fp: int
    tn: int
    fn: int
    failing_runs: int
    survivor_runs: int
    nominal_runs: int
    first_onset_auc_prc: Rate = None
    first_onset_tpr: Rate = None


class SurvivorRow(_Row):
    """How a survivor of a finite run is decided, per ADS × anomaly label: how long the runs
    stayed at the final intensity, and how late after reaching it the failing runs failed.
    ``stable``: the exposure is at least twice the latest such onset (or no run failed after
    full intensity), so a run that survived the whole exposure would most likely keep
    surviving."""

    ads: ModelName
    anomaly: str
    runs: int
    survived: int
    exposure_steps: int
    onsets_after_full: int
    latest_onset_after_full: int | None
    stable: bool


class PreventionRow(_Row):
    """Table 5: one ADS guarded by one guard spec (and detector) against the same runs
    unguarded, over all anomalies (``anomaly="all"``) or one anomaly label.

    The columns added with guard specs default to "not recorded" so that a results file of
    an earlier version still loads (its rows have ``spec=""``).
    """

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
    spec: str = ""
    anomaly: str = "all"
    prevented_of_all_pct: Rate = None
    survivors: int | None = None
    near_miss_survivors: int | None = None
    needless_stop_pct: Rate = None
    needless_stop_clear_pct: Rate = None
    nominal_warnings_per_km: Rate = None
    nominal_edits_per_km: Rate = None
    autonomous_distance_share: Rate = None

    @model_validator(mode="before")
    @classmethod
    def _edits_are_interventions(cls, data: Any) -> Any:
        # an earlier results file names the nominal edit episodes "interventions" only
        if isinstance(data, dict) and "nominal_edits_per_km" not in data:
            data = {**data, "nominal_edits_per_km": data.get("nominal_interventions_per_km")}
        return data


class FrontierRow(_Row):
    """One operating point of one guard on one ADS × detector (``results.json``'s
    ``frontier``): the Table 5 figures of its closed-loop runs over every anomaly, on the
    frontier's runs (:mod:`.frontier`). ``spec``: the guard; ``point``: the FAR multiplier
    (1: the guard as written)."""

    spec: str
    ads: ModelName
    detector: str
    point: float
    misbehaviours: int
    survivors: int | None
    prevented_pct: Rate
    prevented_of_all_pct: Rate
    needless_stop_pct: Rate
    autonomous_distance_share: Rate
    nominal_edits_per_km: Rate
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
    near_miss_cte: float | None = None
    #: guards run although they do not prove (``allow_unproved``): name -> why
    unproved_guards: dict[str, str] = {}


class CampaignResults(_Row):
    """Everything ``results.json`` holds; :meth:`write` and :meth:`read` are the file."""

    table4: tuple[PredictionRow, ...]
    table5: tuple[PreventionRow, ...]
    ttm: tuple[TTMRow, ...]
    score_by_outcome: tuple[OutcomeRow, ...]
    meta: Meta
    survival: tuple[SurvivalRow, ...] = ()
    survivors: tuple[SurvivorRow, ...] = ()
    frontier: tuple[FrontierRow, ...] = ()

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


def campaign_meta(
    cfg: CampaignConfig,
    seconds: float,
    near_miss_cte: float | None = None,
    unproved_guards: dict[str, str] | None = None,
) -> Meta:
    """The :class:`Meta` of a campaign ``cfg`` that took ``seconds``; ``near_miss_cte``: the
    |cross-track error| (m) from which a survivor counts as a near miss in Table 5.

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
        near_miss_cte=near_miss_cte,
        unproved_guards=dict(unproved_guards or {}),
    )
