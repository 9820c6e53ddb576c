"""Quick studies of one driver outside a campaign (:mod:`.evaluation` runs those): the
unguarded misbehaviour rate per anomaly and intensity on unseen tracks (nominal success rate
for ``("none", 0)``), a monitor fitted on the cached nominal data, and one seed driven unguarded
then guarded.

>>> from deepguard.testbed.models import ADSDriver, build_model
>>> rows = misbehaviour_sweep(ADSDriver(build_model("dave2"), "dave2"), tracks=[1000], steps=10,
...                           anomalies=[("none", 0.0)], progress=False)
>>> rows[0]["runs"], rows[0]["anomaly"]
(1, 'none')
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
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


@dataclass(frozen=True)
class SweepRamp:
    """When a sweep's anomalies come in: the intensity ramps from 0 at step ``start`` to each
    anomaly's final intensity over ``steps`` steps.

    >>> SweepRamp(start=50, steps=100).to(0.5)
    Ramp(start=50, duration=100, lo=0.0, hi=0.5)
    """

    start: int = 100
    steps: int = 200

    def to(self, level: float) -> Ramp:
        """The intensity ramp up to the final intensity ``level``."""
        return Ramp(start=self.start, duration=self.steps, lo=0.0, hi=level)


def misbehaviour_sweep(
    driver: Any,
    tracks: Sequence[int],
    steps: int = 800,
    anomalies: Iterable[tuple[str, float]] = (("none", 0.0),),
    ramp: SweepRamp = SweepRamp(),
    log_dir: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Unguarded runs of ``driver`` on ``tracks`` for each ``(anomaly, final intensity)``.

    The intensity ramps in as ``ramp`` says (by default from 0 at step 100 to its final
    value over 200 steps). One row per (anomaly, intensity): runs, runs with a
    misbehaviour, rate, events, crashes.
    """
    from tqdm import tqdm

    rows = []
    for kind, level in anomalies:
        bad = events = crashes = 0
        mean_sps = 0.0
        for track in tqdm(tracks, desc=f"{driver.name} {kind}@{level}", disable=not progress):
            anomaly = AnomalyConfig(kind=kind, seed=track, ramp=ramp.to(level))
            log = (
                None
                if log_dir is None
                else Path(log_dir) / (f"{driver.name}-t{track}-{kind}-{level:g}.csv")
            )
            res = drive(
                DriveConfig(model=driver.name, track=track, steps=steps, anomaly=anomaly),
                driver,
                log=log,
            )
            bad += res.misbehaved
            events += len(res.misbehaviours)
            crashes += res.crashes
            mean_sps += res.steps_per_second / len(tracks)
        rows.append(
            {
                "model": driver.name,
                "anomaly": kind,
                "intensity": level,
                "runs": len(tracks),
                "misbehaved_runs": bad,
                "rate": bad / len(tracks),
                "events": events,
                "crashes": crashes,
                "steps_per_second": round(mean_sps, 1),
            }
        )
    return rows


def nominal_monitor(
    detector: str = "vae",
    spec_name: str = "deepguard-calibrated",
    cache: str | os.PathLike[str] | None = None,
    epochs: int = 10,
    max_frames: int = 4000,
    save: bool = True,
) -> Any:
    """A :class:`deepguard.monitors.Monitor` fitted on the cached nominal data.

    The detector learns the expert's nominal frames; its validation errors calibrate the
    spec's FAR bands and fit the AR filter. Saved under ``<cache>/monitor-<detector>``.
    """
    import numpy as np

    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    from .data import cache_dir, load_dataset

    data = load_dataset(cache=cache)
    frames, groups = data["frames"], data["track"]
    if len(frames) > max_frames:
        keep = np.linspace(0, len(frames) - 1, max_frames).astype(int)
        frames, groups = frames[keep], groups[keep]
    det = make_detector(detector, epochs=epochs, progress=False).fit(frames, groups=groups)
    monitor = Monitor.from_detector(det, load_spec(shipped_spec_path(spec_name)), filter="ar")
    if save:
        monitor.save(cache_dir(cache) / f"monitor-{detector}")
    return monitor


def guarded_vs_unguarded(
    driver: Any,
    monitor: Any,
    track: int,
    anomaly: AnomalyConfig,
    steps: int = 800,
    spec_name: str = "deepguard-calibrated",
    log_dir: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """The same seed and anomaly, unguarded then guarded: when did the guard escalate, and
    when did the unguarded ADS misbehave?"""
    from .guard_builder import guard_of_spec

    guard = guard_of_spec(spec_name, monitor)
    logs = (
        (None, None)
        if log_dir is None
        else (
            Path(log_dir) / f"{driver.name}-t{track}-{anomaly.kind}-raw.csv",
            Path(log_dir) / f"{driver.name}-t{track}-{anomaly.kind}-guarded.csv",
        )
    )
    raw = drive(
        DriveConfig(model=driver.name, track=track, steps=steps, anomaly=anomaly),
        driver,
        log=logs[0],
    )
    g = drive(
        DriveConfig(
            model=driver.name,
            track=track,
            steps=steps,
            anomaly=anomaly,
            guarded=True,
            spec=spec_name,
        ),
        driver,
        guard,
        log=logs[1],
    )
    first_bad = raw.misbehaviours[0].step if raw.misbehaviours else None
    first_bad_guarded = next((m.step for m in g.misbehaviours), None)
    return {
        "track": track,
        "anomaly": anomaly.kind,
        "unguarded_first_misbehaviour_step": first_bad,
        "unguarded_misbehaviours": len(raw.misbehaviours),
        "guarded_first_level_step": {f"L{k}": v for k, v in sorted(g.first_level_step.items())},
        "guarded_misbehaviours": len(g.misbehaviours),
        "guarded_first_misbehaviour_step": first_bad_guarded,
        "handovers": g.handovers,
        "escalated_before": first_bad is not None
        and 3 in g.first_level_step
        and g.first_level_step[1] <= g.first_level_step[2] <= g.first_level_step[3] < first_bad,
    }
