"""``results.json`` of a highway campaign, typed: the CarRacing row models of
:mod:`deepguard.testbed.results` with one change, and the highway's own rows.

The shared row models pin ``ads`` to the CarRacing ADS names (``Literal["dave2", "epoch",
"chauffeur"]``), so a highway row, whose ADS is ``cnn``, would not validate. Each highway row
model is the shared one with ``ads: str``; the shared table functions
(:mod:`deepguard.testbed.tables`) compute the rows under a CarRacing name and :func:`as_highway`
re-validates each as the highway model with the real name (every other field as computed).

>>> from deepguard.testbed.results import SurvivorRow
>>> row = SurvivorRow(ads="dave2", anomaly="fog@1", runs=3, survived=2, exposure_steps=90,
...                   onsets_after_full=0, latest_onset_after_full=None, stable=True)
>>> as_highway(row, "cnn").ads
'cnn'
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict

from deepguard.testbed import results as shared
from deepguard.testbed.metrics import WindowProtocol
from deepguard.testbed.results import Rate

__all__ = [
    "PLACEHOLDER_ADS",
    "CollisionRow",
    "HighwayMeta",
    "HighwayResults",
    "LoopRatioRow",
    "as_highway",
]

#: The CarRacing name the shared table functions are called with (then replaced).
PLACEHOLDER_ADS = "dave2"


class PredictionRow(shared.PredictionRow):
    """Table 4 (:class:`deepguard.testbed.results.PredictionRow`, any ADS name)."""

    ads: str


class TTMRow(shared.TTMRow):
    """The time-to-misbehaviour curve, any ADS name."""

    ads: str


class SurvivalRow(shared.SurvivalRow):
    """Survival-aware prediction, any ADS name."""

    ads: str


class SurvivorRow(shared.SurvivorRow):
    """How a survivor of a finite run is decided, any ADS name."""

    ads: str


class PreventionRow(shared.PreventionRow):
    """Table 5, any ADS name."""

    ads: str


class OutcomeRow(shared.OutcomeRow):
    """DeepGuard's score by run outcome, any ADS name."""

    ads: str


_HIGHWAY = {
    shared.PredictionRow: PredictionRow,
    shared.TTMRow: TTMRow,
    shared.SurvivalRow: SurvivalRow,
    shared.SurvivorRow: SurvivorRow,
    shared.PreventionRow: PreventionRow,
    shared.OutcomeRow: OutcomeRow,
}


def as_highway(row: BaseModel, ads: str) -> Any:
    """``row`` (a shared row model) as its highway model, with ``ads`` as the ADS name."""
    return _HIGHWAY[type(row)].model_validate({**row.model_dump(), "ads": ads})


class _Row(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid")


class CollisionRow(_Row):
    """Collisions per guard and anomality, counted per run (stricter than Table 5's windows:
    a guarded run that collides at any time counts): ``prevented_runs`` collided unguarded and
    not guarded, ``new_collision_runs`` collided guarded only."""

    spec: str
    ads: str
    anomaly: str
    runs: int
    unguarded_collision_runs: int
    guarded_collision_runs: int
    prevented_runs: int
    new_collision_runs: int
    prevented_pct: Rate
    #: survivors of every requirement (unguarded) that the guard stopped or handed over
    survivors: int
    needless_stop_runs: int
    needless_stop_pct: Rate


class LoopRatioRow(_Row):
    """Loop throughput guarded / unguarded, interleaved pairs of nominal runs in one process."""

    spec: str
    pairs: int
    steps: int
    unguarded_steps_per_s: float
    guarded_steps_per_s: float
    ratio: float
    ratios: tuple[float, ...]


class HighwayMeta(_Row):
    """How the results were made."""

    campaign: str
    environment: str
    env_id: str
    train_seeds: tuple[int, ...]
    calibration_seeds: tuple[int, ...]
    test_seeds: tuple[int, ...]
    anomalies: tuple[str, ...]
    steps: int
    fps: float
    threshold_far: float
    protocol: WindowProtocol
    seconds: float
    stage_seconds: dict[str, float]
    machine: str
    versions: dict[str, str]
    near_miss_offset: float
    guards: dict[str, str]
    signal_cuts: dict[str, dict[str, tuple[float, ...]]]
    notes: tuple[str, ...] = ()


class HighwayResults(_Row):
    """Everything ``results.json`` holds; :meth:`write` and :meth:`read` are the file."""

    table4: tuple[PredictionRow, ...]
    table5: tuple[PreventionRow, ...]
    table5_collisions: tuple[PreventionRow, ...]
    collisions: tuple[CollisionRow, ...]
    ttm: tuple[TTMRow, ...]
    score_by_outcome: tuple[OutcomeRow, ...]
    survival: tuple[SurvivalRow, ...]
    survivors: tuple[SurvivorRow, ...]
    loop_ratio: tuple[LoopRatioRow, ...]
    meta: HighwayMeta

    def write(self, path: str | os.PathLike[str]) -> Path:
        """Write the results as JSON to ``path``; returns it."""
        path = Path(path)
        path.write_text(self.model_dump_json(indent=1))
        return path

    @classmethod
    def read(cls, path: str | os.PathLike[str]) -> HighwayResults:
        """Load and validate a ``results.json``."""
        return cls.model_validate_json(Path(path).read_text(encoding="utf-8"))


def machine_and_versions() -> tuple[str, dict[str, str]]:
    """The machine (platform, CPU count) and the package versions of the run."""
    import platform
    from importlib.metadata import PackageNotFoundError, version

    names = ("deepguard-rt", "highway-env", "gymnasium", "torch", "numpy", "pygame-ce")
    versions = {}
    for name in names:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = "not installed"
    cpus = os.cpu_count() or 0
    return f"{platform.platform()}, {platform.machine()}, {cpus} CPU cores", versions
