"""Campaigns: many runs, one table. Nominal success rate on unseen tracks and unguarded
misbehaviour rates per anomaly type and intensity.

>>> from deepguard.testbed.models import ADSDriver, build_model
>>> rows = run_campaign(ADSDriver(build_model("dave2"), "dave2"), tracks=[1000], steps=10,
...                     anomalies=[("none", 0.0)])
>>> rows[0]["runs"], rows[0]["anomaly"]
(1, 'none')
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from .anomalies import AnomalyConfig, Ramp
from .data import EVAL_SEED0
from .loop import DriveConfig, drive


def unseen_tracks(n: int = 10, first: int = EVAL_SEED0) -> list[int]:
    """Seeds of ``n`` tracks never used for training (``>= 1000``).

    >>> unseen_tracks(3)
    [1000, 1001, 1002]
    """
    return list(range(first, first + n))


def run_campaign(
    driver: Any,
    tracks: Sequence[int],
    steps: int = 800,
    anomalies: Iterable[tuple[str, float]] = (("none", 0.0),),
    ramp_start: int = 100,
    ramp_steps: int = 200,
    log_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Unguarded runs of ``driver`` on ``tracks`` for each ``(anomaly, final intensity)``.

    The intensity ramps from 0 at ``ramp_start`` to its final value over ``ramp_steps``.
    One row per (anomaly, intensity): runs, runs with a misbehaviour, rate, events, crashes.
    """
    from tqdm import tqdm

    rows = []
    for kind, level in anomalies:
        bad = events = crashes = 0
        mean_sps = 0.0
        for track in tqdm(tracks, desc=f"{driver.name} {kind}@{level}", disable=not progress):
            anomaly = AnomalyConfig(kind=kind, seed=track,
                                    ramp=Ramp(start=ramp_start, duration=ramp_steps, lo=0.0,
                                              hi=level))
            log = None if log_dir is None else Path(log_dir) / (
                f"{driver.name}-t{track}-{kind}-{level:g}.csv")
            res = drive(DriveConfig(model=driver.name, track=track, steps=steps,
                                    anomaly=anomaly), driver, log=log)
            bad += res.misbehaved
            events += len(res.misbehaviours)
            crashes += res.crashes
            mean_sps += res.steps_per_second / len(tracks)
        rows.append({"model": driver.name, "anomaly": kind, "intensity": level,
                     "runs": len(tracks), "misbehaved_runs": bad,
                     "rate": bad / len(tracks), "events": events, "crashes": crashes,
                     "steps_per_second": round(mean_sps, 1)})
    return rows
