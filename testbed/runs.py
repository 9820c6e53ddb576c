"""Driving a campaign's run sets into its :class:`~.cells.CellStore`: every run of
:attr:`CampaignConfig.runs <.config.CampaignConfig.runs>` of one ADS (unguarded, or guarded by
one monitor), each recorded to ``<cell>/run.csv`` (and its frames), and the raw per-frame errors
of a detector on a recorded run. A cell already done is read back, not redone.

>>> from deepguard.testbed.config import AnomalySetting
>>> run_key("unguarded/dave2", AnomalySetting(kind="fog"), 1000)
'unguarded/dave2/fog@1/track1000'
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .cells import CellStore
from .config import AnomalySetting, CampaignConfig
from .recording import read_run


class RecordedRun(NamedTuple):
    """One run of a run set: its anomaly (None: nominal), its track and its cell."""

    setting: AnomalySetting | None
    track: int
    key: str


def run_key(prefix: str, setting: AnomalySetting | None, track: int) -> str:
    """The cell of the run on ``track`` under ``setting`` in the run set ``prefix``."""
    return f"{prefix}/{setting.label if setting else 'nominal'}/track{track}"


def drive_cell(
    store: CellStore,
    run: RecordedRun,
    cfg: CampaignConfig,
    *,
    ads: str,
    driver: Any,
    monitor: Any = None,
    enforcer: Any = None,
    save_frames: bool = False,
    detector: str = "",
    threshold: float | None = None,
) -> dict[str, Any]:
    """Drive one run (guarded when ``monitor`` is given) into its cell; its summary."""
    from .anomalies import AnomalyConfig, Ramp
    from .loop import DriveConfig, drive

    if store.done(run.key):
        return store.summary(run.key)
    setting = run.setting
    anomaly = AnomalyConfig(
        kind=setting.kind if setting else "none",
        ramp=Ramp(start=cfg.ramp_start, duration=cfg.ramp_steps, hi=setting.intensity)
        if setting
        else Ramp(),
        seed=run.track,
    )
    config = DriveConfig(
        model=ads,
        track=run.track,
        steps=cfg.steps,
        anomaly=anomaly,
        guarded=monitor is not None,
        spec=cfg.spec,
        save_frames=save_frames,
        detector=detector,
        threshold=threshold,
    )
    log = store.path(run.key) / "run.csv"
    result = drive(config, driver, monitor=monitor, enforcer=enforcer, log=log)
    summary = {
        "misbehaviours": [m.step for m in result.misbehaviours],
        "crashes": result.crashes,
        "max_level": result.max_level,
        "handovers": result.handovers,
        "interventions": result.interventions,
        "seconds": result.seconds,
        "steps": result.steps,
    }
    store.mark(run.key, summary)
    return summary


def drive_runs(
    store: CellStore, prefix: str, cfg: CampaignConfig, progress: bool, **drive: Any
) -> list[RecordedRun]:
    """Drive (or reuse) every run of ``cfg.runs`` under ``prefix`` (``drive``: the keywords of
    :func:`drive_cell`)."""
    from tqdm import tqdm

    runs = []
    for setting, track in tqdm(cfg.runs, desc=f"{prefix} runs", disable=not progress):
        run = RecordedRun(setting, track, run_key(prefix, setting, track))
        drive_cell(store, run, cfg, **drive)
        runs.append(run)
    return runs


def read_logs(store: CellStore, runs: list[RecordedRun]) -> dict[str, dict[str, np.ndarray]]:
    """The recorded log of every run, by cell key."""
    return {run.key: read_run(store.root / run.key / "run.csv") for run in runs}


def errors_cell(store: CellStore, key: str, run: RecordedRun, scorer: Any) -> np.ndarray:
    """Raw per-frame errors (``scorer(frames)``) on the frames recorded by ``run``, cached in
    cell ``key``."""
    path = store.root / key / "errors.npy"
    if store.done(key) and path.is_file():
        return np.load(path)
    with np.load(store.root / run.key / "run.frames.npz") as z:
        frames = z["frames"]
    errors = np.asarray(scorer(frames), dtype=np.float64)
    store.path(key)
    np.save(path, errors)
    store.mark(key, {"frames": int(len(errors))})
    return errors
