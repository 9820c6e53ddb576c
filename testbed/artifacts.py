"""The trained artifacts of a campaign, built once and then reused from the cache: the nominal
expert dataset, the behavioural-cloning ADS and DeepGuard's monitors.

Their cache folders are named after what they were made from (training tracks, steps, epochs,
filter and FAR), so that campaigns with other budgets do not share them. The ``ensure_*``
functions build what is missing (in the campaign's driver process); the ``load_*`` ones only
read the cache (in the workers of a parallel campaign, which never train).

>>> from deepguard.testbed.config import quick_demo_config
>>> artifact_tag(quick_demo_config())
't1-2-3-s300'
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .cells import artifact_fingerprints
from .config import CampaignConfig

if TYPE_CHECKING:
    from deepguard.monitors import Monitor

    from .deeproad import DeepRoadValidator
    from .guards import GuardPlan
    from .models import ADSDriver


def artifact_tag(cfg: CampaignConfig) -> str:
    """The dataset's name in the cache: training tracks and steps per track."""
    tracks = "-".join(map(str, cfg.train_tracks))
    return f"t{tracks}-s{cfg.collect_steps}"


def ensure_dataset(cfg: CampaignConfig, cache: Path, progress: bool) -> dict[str, np.ndarray]:
    """The nominal expert dataset on the training tracks (collected once, then cached)."""
    from .data import CollectConfig, collect, dataset_path, load_dataset

    tag = artifact_tag(cfg)
    if dataset_path(tag, cache).exists():
        return load_dataset(tag, cache)
    return collect(
        CollectConfig(seeds=cfg.train_tracks, steps=cfg.collect_steps, tag=tag),
        cache=cache,
        progress=progress,
    )


def ads_folder(cfg: CampaignConfig, cache: Path) -> Path:
    """Where the ADS models of ``cfg`` are cached.

    >>> from deepguard.testbed.config import quick_demo_config
    >>> ads_folder(quick_demo_config(), Path("c")).as_posix()
    'c/ads/t1-2-3-s300-e1'
    """
    return cache / "ads" / f"{artifact_tag(cfg)}-e{cfg.ads_epochs}"


def monitor_folder(name: str, cfg: CampaignConfig, cache: Path) -> Path:
    """Where DeepGuard's monitor for detector ``name`` of ``cfg`` is cached.

    >>> from deepguard.testbed.config import quick_demo_config
    >>> monitor_folder("vae", quick_demo_config(), Path("c")).as_posix()
    'c/monitors/t1-2-3-s300-e2/vae-h10-max-far0.05'
    """
    return (
        cache
        / "monitors"
        / f"{artifact_tag(cfg)}-e{cfg.detector_epochs}"
        / (f"{name}-h{cfg.ar_horizon}-{cfg.ar_mode}-far{cfg.threshold_far:g}")
    )


def load_ads(name: str, cfg: CampaignConfig, cache: Path) -> ADSDriver:
    """The cached ADS ``name`` as a driver; :class:`~.errors.ArtifactMissing` if not built."""
    from .models import ADSDriver, load_model

    return ADSDriver(load_model(name, ads_folder(cfg, cache)), name)


def load_monitor(name: str, cfg: CampaignConfig, cache: Path) -> Monitor:
    """The cached monitor of detector ``name``; ``ArtifactError`` if missing or stale."""
    from deepguard.monitors import Monitor

    return Monitor.load(monitor_folder(name, cfg, cache), backend=cfg.monitor_backend)


def ensure_ads(
    name: str, data: dict[str, np.ndarray], cfg: CampaignConfig, cache: Path, progress: bool
) -> ADSDriver:
    """The behavioural-cloning ADS ``name`` as a driver (trained once, then cached)."""
    from .errors import ArtifactMissing
    from .models import ADSDriver, TrainConfig, load_model, train_ads

    folder = ads_folder(cfg, cache)
    folder.mkdir(parents=True, exist_ok=True)
    try:
        model = load_model(name, folder)
    except ArtifactMissing:
        model, _ = train_ads(
            name, data, TrainConfig(epochs=cfg.ads_epochs), cache=folder, progress=progress
        )
    return ADSDriver(model, name)


def ensure_monitor(
    name: str, data: dict[str, np.ndarray], cfg: CampaignConfig, cache: Path, progress: bool
) -> Monitor:
    """DeepGuard's monitor for detector ``name`` (trained once, then cached): the autoencoder
    trained on the nominal frames (its calibration errors are the out-of-fold errors of whole
    training tracks), its AR(m) filter and the spec's bands, as
    :meth:`deepguard.monitors.Monitor.from_detector` calibrates them (the Gamma fit of the
    *filtered* nominal series, so that θ(FAR) is the false-alarm rate of the score compared)."""
    import torch

    from deepguard.monitors import ArtifactError, Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    folder = monitor_folder(name, cfg, cache)
    try:
        return Monitor.load(folder, backend=cfg.monitor_backend)
    except ArtifactError:  # missing or stale: train anew
        pass
    detector = make_detector(
        name, epochs=cfg.detector_epochs, far=cfg.threshold_far, progress=progress
    )
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # training uses both cores; the loop runs single-threaded
    try:
        detector.fit(data["frames"], groups=data["track"])
    finally:
        torch.set_num_threads(threads)
    spec = load_spec(shipped_spec_path(cfg.spec))
    monitor = Monitor.from_detector(detector, spec, horizon=cfg.ar_horizon, mode=cfg.ar_mode)
    monitor.save(folder)
    return monitor.use_backend(cfg.monitor_backend)


def nominal_drives_folder(ads: str, cfg: CampaignConfig, cache: Path) -> Path:
    """Cache folder of the ADS's own nominal drives on the calibration tracks.

    >>> from deepguard.testbed.config import quick_demo_config
    >>> nominal_drives_folder("dave2", quick_demo_config(), Path("c")).parent.name
    'nominal-drives'
    """
    tracks = "-".join(str(t) for t in cfg.calibration_tracks)
    return ads_folder(cfg, cache) / "nominal-drives" / f"{ads}-t{tracks}-s{cfg.steps}"


def ensure_nominal_drives(
    ads: str, driver: ADSDriver, cfg: CampaignConfig, cache: Path, progress: bool
) -> tuple[list[dict[str, np.ndarray]], list[np.ndarray]]:
    """The ADS's unguarded nominal runs on ``cfg.calibration_tracks`` (driven once, then
    cached): their logs and frames, what the vehicle-state and uncertainty signals are
    calibrated on (:func:`~.guards.calibrated_signals`)."""
    from .loop import DriveConfig, drive
    from .recording import read_run

    folder = nominal_drives_folder(ads, cfg, cache)
    logs, frames = [], []
    for track in cfg.calibration_tracks:
        log = folder / f"track{track}.csv"
        frames_file = log.with_suffix(".frames.npz")
        if not frames_file.is_file():
            folder.mkdir(parents=True, exist_ok=True)
            config = DriveConfig(
                model=ads, track=track, steps=cfg.steps, spec=cfg.spec, save_frames=True
            )
            drive(config, driver, log=log, progress=progress)
        logs.append(read_run(log))
        with np.load(frames_file) as z:
            frames.append(z["frames"])
    return logs, frames


def ads_signals(
    plans: dict[str, GuardPlan],
    ads: str,
    driver: Any,
    cfg: CampaignConfig,
    cache: Path,
    progress: bool = False,
) -> dict[str, dict[str, Any]]:
    """The calibrated signal monitors the guards read for ``ads``, by guard then signal (empty
    when they read only ``novelty``), from its cached nominal drives (driven first when
    missing)."""
    from .guards import calibrated_signals, reads_other_signals

    if not reads_other_signals(plans):
        return {}

    logs, frames = ensure_nominal_drives(ads, driver, cfg, cache, progress)
    return calibrated_signals(plans, logs, frames, driver)


@dataclass(frozen=True)
class CampaignArtifacts:
    """What the cells of a campaign are driven and scored with, built (or loaded) once in the
    driver process: the dataset, the DeepRoad validator, the ADS drivers and the monitors."""

    data: dict[str, np.ndarray]
    validator: DeepRoadValidator | None
    drivers: dict[str, ADSDriver]
    monitors: dict[str, Monitor]
    #: per ADS: the guards' calibrated signal monitors, by guard then signal
    signals: dict[str, dict[str, Any]]
    #: per ADS: each signal scored alone (one cut at θ(FAR)), by signal
    alone: dict[str, dict[str, Any]]

    def fingerprints(self, guards: dict[str, GuardPlan]) -> dict[str, str]:
        """What the cells are computed with (``artifacts.json``): the trained artifacts, each
        guard's automaton and each calibrated signal's cut points."""
        prints: dict[str, str] = {}
        for ads, driver in self.drivers.items():
            prints.update(artifact_fingerprints(ads, driver, self.monitors))
            for guard, monitors in self.signals[ads].items():
                for name, mon in monitors.items():
                    cuts = tuple(round(c, 12) for c in mon.bands.cuts)
                    prints[f"signal {ads}/{guard}/{name}"] = repr(cuts)
        for name, plan in guards.items():
            prints[f"guard {name}"] = plan.fingerprint
        return prints


def campaign_artifacts(
    cfg: CampaignConfig, cache: Path, progress: bool, guards: dict[str, GuardPlan]
) -> CampaignArtifacts:
    """Build (or load from ``cache``) every artifact of the campaign, in the driver process:
    the trained ones, and each ADS's nominal drives on the calibration tracks with the signal
    monitors calibrated on them."""
    from .deeproad import DeepRoadValidator
    from .guards import calibrated_signals, reads_other_signals
    from .survival import alone_monitors

    data = ensure_dataset(cfg, cache, progress)
    validator = (
        DeepRoadValidator(far=cfg.threshold_far).fit(data["frames"], groups=data["track"])
        if cfg.deeproad
        else None
    )
    drivers = {ads: ensure_ads(ads, data, cfg, cache, progress) for ads in cfg.ads}
    monitors = {d: ensure_monitor(d, data, cfg, cache, progress) for d in cfg.detectors}
    signals: dict[str, dict[str, Any]] = {}
    alone: dict[str, dict[str, Any]] = {}
    for ads, driver in drivers.items():  # the nominal drives are read once per ADS
        needed = cfg.survival_signals or reads_other_signals(guards)
        logs, frames = (
            ensure_nominal_drives(ads, driver, cfg, cache, progress) if needed else ([], [])
        )
        signals[ads] = calibrated_signals(guards, logs, frames, driver) if logs else {}
        alone[ads] = alone_monitors(cfg.survival_signals, cfg.threshold_far, logs, frames, driver)
    return CampaignArtifacts(data, validator, drivers, monitors, signals, alone)
