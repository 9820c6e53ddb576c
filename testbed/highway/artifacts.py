"""The trained artifacts of a highway campaign, built once and cached (as
:mod:`deepguard.testbed.artifacts` does for CarRacing) under ``CACHE/highway/<tag>/``: the
expert's nominal drives, the behaviour-cloned ADS, the camera monitor, and the ADS's own
nominal drives on the calibration seeds (what the vehicle and uncertainty signals are
calibrated on). A folder is named after what it was made from
(:attr:`~.config.HighwayCampaign.artifact_tag`), so campaigns with other budgets do not share
it; nothing is downloaded.

>>> from deepguard.testbed.highway.config import HighwayCampaign
>>> cache_folder(HighwayCampaign(environment="highway"), Path("c")).as_posix()
'c/highway/s1-16x16-n150-e15'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .ads import ADS_NAME, BCConfig, CnnDriver, load_cnn, save_cnn, targets, train_cnn
from .config import HighwayCampaign
from .data import collect_expert, load_data, save_data
from .loop import RunSetup, drive_run
from .signals import current_frame

__all__ = ["HighwayArtifacts", "build_artifacts", "cache_folder"]


def cache_folder(cfg: HighwayCampaign, cache: Path) -> Path:
    """The campaign's artifact folder in ``cache``."""
    return Path(cache) / "highway" / cfg.artifact_tag


@dataclass(frozen=True)
class HighwayArtifacts:
    """What the runs are driven and scored with: the ADS network and driver, the camera
    monitor (bands of the paper spec; each guard rebands it), its raw scorer's training
    frames (DeepRoad), and the ADS's nominal calibration drives (observations and readings
    per seed). ``seconds``: what building each took (0 when read from the cache)."""

    folder: Path
    model: Any
    driver: CnnDriver
    camera: Any
    train_frames: np.ndarray
    train_groups: np.ndarray
    nominal_observations: list[list[Any]]
    nominal_readings: list[list[Any]]
    seconds: dict[str, float]


def _timed(seconds: dict[str, float], name: str, start: float) -> None:
    import time

    seconds[name] = round(time.perf_counter() - start, 1)


def _data(cfg: HighwayCampaign, folder: Path, progress: bool, seconds: dict[str, float]) -> Any:
    import time

    path = folder / "expert.npz"
    if path.is_file():
        return load_data(path)
    t0 = time.perf_counter()
    data = collect_expert(cfg.train_seeds, cfg.collect_steps, cfg.env, progress=progress)
    save_data(data, path)
    _timed(seconds, "collect", t0)
    return data


def _ads(cfg: HighwayCampaign, folder: Path, data: Any, progress: bool, seconds: dict) -> Any:
    import time

    from deepguard.testbed.errors import ArtifactMissing

    try:
        return load_cnn(folder)
    except ArtifactMissing:
        pass
    t0 = time.perf_counter()
    labels = targets(data["actions"], cfg.env.max_accel, cfg.env.max_brake)
    model, _ = train_cnn(
        data["camera"], data["radar"], labels, BCConfig(epochs=cfg.ads_epochs), progress
    )
    save_cnn(model, folder)
    _timed(seconds, "train_ads", t0)
    return load_cnn(folder)


def _camera(cfg: HighwayCampaign, folder: Path, data: Any, progress: bool, seconds: dict) -> Any:
    import time

    from deepguard.monitors import ArtifactError, Monitor, make_detector
    from deepguard.specs import Signal

    where = folder / f"{cfg.detector}-e{cfg.detector_epochs}-h{cfg.ar_horizon}"
    try:
        return Monitor.load(where)
    except ArtifactError:
        pass
    t0 = time.perf_counter()
    frames = data["camera"][..., 1:2]
    detector = make_detector(
        cfg.detector,
        crop=(0, 0, 0, 0),
        resize=(48, 48),
        epochs=cfg.detector_epochs,
        far=cfg.threshold_far,
        progress=progress,
    )
    detector.fit(frames, groups=data["seed"])
    # saved with the paper's calibrated cuts; each guard rebands it with its own novelty cuts
    bands = Signal(scale="far", cuts={"B1": 0.05, "B2": 0.01, "B3": 0.001})
    monitor = Monitor.from_detector(detector, bands, horizon=cfg.ar_horizon, mode="max")
    monitor.save(where)
    _timed(seconds, f"train_{cfg.detector}", t0)
    return monitor


def _nominal_drives(
    cfg: HighwayCampaign, folder: Path, driver: CnnDriver, progress: bool, seconds: dict
) -> tuple[list[list[Any]], list[list[Any]]]:
    """The ADS's unguarded drives on the calibration seeds (driven once, then cached)."""
    import time

    from .signals import HighwayReading

    path = folder / f"nominal-{ADS_NAME}-{'-'.join(map(str, cfg.calibration_seeds))}.npz"
    if not path.is_file():
        t0 = time.perf_counter()
        arrays: dict[str, np.ndarray] = {}
        for seed in cfg.calibration_seeds:
            setup = RunSetup(seed, None, cfg.ramp, cfg.steps, env=cfg.env)
            trace = drive_run(setup, driver, keep_inputs=True)
            arrays[f"camera{seed}"] = np.asarray([o["camera"] for o in trace.observations])
            arrays[f"radar{seed}"] = np.asarray([o["radar"] for o in trace.observations])
            arrays[f"reading{seed}"] = np.asarray(trace.readings, dtype=np.float64)
            if progress:
                print(f"  nominal drive seed {seed}: {len(trace.readings)} steps", flush=True)
        save_data(arrays, path)
        _timed(seconds, "nominal_drives", t0)
    stored = load_data(path)
    observations, readings = [], []
    for seed in cfg.calibration_seeds:
        cams, radars = stored[f"camera{seed}"], stored[f"radar{seed}"]
        observations.append([{"camera": c, "radar": r} for c, r in zip(cams, radars)])
        readings.append([HighwayReading(*map(float, row)) for row in stored[f"reading{seed}"]])
    return observations, readings


def build_artifacts(cfg: HighwayCampaign, cache: Path, progress: bool) -> HighwayArtifacts:
    """Build what is missing, read the rest from the cache."""
    import torch

    folder = cache_folder(cfg, cache)
    folder.mkdir(parents=True, exist_ok=True)
    seconds: dict[str, float] = {}
    torch.set_num_threads(1)  # two threads on two shared cores ran 13x slower here
    data = _data(cfg, folder, progress, seconds)
    model = _ads(cfg, folder, data, progress, seconds)
    driver = CnnDriver(model, cfg.env.max_accel, cfg.env.max_brake)
    camera = _camera(cfg, folder, data, progress, seconds)
    observations, readings = _nominal_drives(cfg, folder, driver, progress, seconds)
    frames = np.asarray([current_frame({"camera": c}) for c in data["camera"]])
    return HighwayArtifacts(
        folder=folder,
        model=model,
        driver=driver,
        camera=camera,
        train_frames=frames,
        train_groups=data["seed"],
        nominal_observations=observations,
        nominal_readings=readings,
        seconds=seconds,
    )
