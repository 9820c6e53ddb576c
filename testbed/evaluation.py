"""The end-to-end evaluation: ``deepguard demo`` and ``deepguard evaluate`` (paper Tables 4-5).

One campaign = train (or reuse) the ADS models and detectors, drive unguarded runs on unseen
tracks with ramped anomalies plus nominal runs (frames recorded), score the **same recorded
frames** with every approach side by side — DeepGuard (AR-filtered score), SelfOracle (window
maximum over raw losses, as its code does), DeepRoad-style input validation — compute the window
protocol metrics (Table 4) and the time-to-misbehaviour curve, then drive the same seeds and
ramps guarded by each DeepGuard monitor (Table 5), and write ``results.json``, ``report.md`` and
plots. Every finished run ("cell") is stored as it completes: a killed campaign restarted with
the same command redoes none of them.

>>> CampaignConfig().ads
('dave2',)
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from .metrics import RunTrace, WindowProtocol, evaluate, frame_metrics, ttm_curve

APPROACHES = ("DeepGuard", "SelfOracle", "DeepRoad")


class AnomalySetting(BaseModel):
    """One anomaly condition: effect(s) and the intensity the ramp ends at."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: str
    intensity: float = Field(1.0, gt=0, le=1)

    @property
    def label(self) -> str:
        """``fog@1.0``."""
        return f"{self.kind}@{self.intensity:g}"


class CampaignConfig(BaseModel):
    """A campaign: the matrix of ADS × detectors × anomalies × tracks, and its budgets."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = "demo"
    ads: tuple[Literal["dave2", "epoch", "chauffeur"], ...] = ("dave2",)
    detectors: tuple[Literal["sae", "dae", "denoising", "vae", "cae", "lstm"], ...] = (
        "vae",
        "denoising",
        "dae",
    )
    deeproad: bool = True
    anomalies: tuple[AnomalySetting, ...] = (
        AnomalySetting(kind="fog"),
        AnomalySetting(kind="rain"),
        AnomalySetting(kind="snow"),
        AnomalySetting(kind="night"),
    )
    train_tracks: tuple[int, ...] = tuple(range(1, 11))
    test_tracks: tuple[int, ...] = (1000, 1001, 1002)
    steps: int = Field(600, ge=50, description="control steps per run")
    ramp_start: int = Field(100, ge=0)
    ramp_steps: int = Field(300, ge=1)
    collect_steps: int = Field(1200, ge=50)
    ads_epochs: int = Field(5, ge=1)
    detector_epochs: int = Field(10, ge=1)
    threshold_far: float = Field(0.05, gt=0, lt=1)
    spec: Literal["deepguard-calibrated", "deepguard"] = "deepguard-calibrated"
    ar_horizon: int = Field(10, ge=1, description="AR forecast horizon (steps)")
    ar_mode: Literal["forecast", "max"] = "max"
    selforacle_window: int = Field(15, ge=1, description="SelfOracle window-max length")
    protocol: WindowProtocol = WindowProtocol()
    guarded: bool = True
    guarded_detectors: tuple[str, ...] | None = Field(
        None, description="detectors whose DeepGuard monitor drives guarded runs (None = all)"
    )

    @model_validator(mode="after")
    def _disjoint(self) -> CampaignConfig:
        shared = sorted(set(self.train_tracks) & set(self.test_tracks))
        if shared:
            raise ValueError(f"test tracks must be unseen: {shared} are also training tracks")
        unknown = sorted(set(self.guarded_detectors or ()) - set(self.detectors))
        if unknown:
            raise ValueError(f"guarded_detectors {unknown} are not among the detectors")
        return self

    @property
    def runs(self) -> list[tuple[AnomalySetting | None, int]]:
        """(anomaly or None for nominal, track) of every run of one ADS."""
        settings: list[AnomalySetting | None] = [None, *self.anomalies]
        return [(s, track) for s in settings for track in self.test_tracks]


def demo_config() -> CampaignConfig:
    """``deepguard demo``: DAVE-2; VAE, denoising and deep AE scored side by side with
    SelfOracle and DeepRoad; guarded runs with the paper's best detector, the VAE."""
    return CampaignConfig(guarded_detectors=("vae",))


def quick_demo_config() -> CampaignConfig:
    """The reduced demo that CI runs (``deepguard demo --quick``)."""
    return CampaignConfig(
        name="demo-quick",
        detectors=("vae",),
        anomalies=(AnomalySetting(kind="fog"),),
        train_tracks=(1, 2, 3),
        test_tracks=(1000,),
        steps=260,
        ramp_start=30,
        ramp_steps=120,
        collect_steps=300,
        ads_epochs=1,
        detector_epochs=2,
    )


def load_campaign(path: str | os.PathLike[str]) -> CampaignConfig:
    """Read and validate a campaign YAML (errors name the field and line, like specs)."""
    from deepguard.specs import SpecError, parse_yaml_model

    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpecError(f"cannot read campaign: {exc.strerror or exc}", source=str(path)) from exc
    return parse_yaml_model(text, CampaignConfig, source=str(path))


# --------------------------------------------------------------------------- resumable cells
class CellStore:
    """Finished cells of a campaign under ``root``: a cell is done once its marker exists.

    >>> import tempfile
    >>> store = CellStore(tempfile.mkdtemp())
    >>> store.done("a/b"), store.mark("a/b", {"x": 1}), store.done("a/b"), store.summary("a/b")
    (False, None, True, {'x': 1})
    """

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.root = Path(root)
        self.root.mkdir(parents=True, exist_ok=True)

    def path(self, key: str) -> Path:
        """Folder for the artifacts of cell ``key``."""
        p = self.root / key
        p.mkdir(parents=True, exist_ok=True)
        return p

    def _marker(self, key: str) -> Path:
        return self.root / key / "done.json"

    def done(self, key: str) -> bool:
        """Whether cell ``key`` finished."""
        return self._marker(key).is_file()

    def mark(self, key: str, summary: dict[str, Any]) -> None:
        """Record cell ``key`` as finished (atomically: written, then renamed)."""
        marker = self._marker(key)
        marker.parent.mkdir(parents=True, exist_ok=True)
        tmp = marker.with_suffix(".tmp")
        tmp.write_text(json.dumps(summary, indent=1, default=float))
        tmp.replace(marker)

    def summary(self, key: str) -> dict[str, Any]:
        """What :meth:`mark` stored for ``key``."""
        return json.loads(self._marker(key).read_text())


# --------------------------------------------------------------------------- artifacts
def _tag(cfg: CampaignConfig) -> str:
    tracks = "-".join(map(str, cfg.train_tracks))
    return f"t{tracks}-s{cfg.collect_steps}"


def ensure_dataset(cfg: CampaignConfig, cache: Path, progress: bool) -> dict[str, np.ndarray]:
    """The nominal expert dataset on the training tracks (collected once, then cached)."""
    from .data import CollectConfig, collect, dataset_path, load_dataset

    tag = _tag(cfg)
    if dataset_path(tag, cache).exists():
        return load_dataset(tag, cache)
    return collect(
        CollectConfig(seeds=cfg.train_tracks, steps=cfg.collect_steps, tag=tag),
        cache=cache,
        progress=progress,
    )


def ensure_ads(
    name: str, data: dict[str, np.ndarray], cfg: CampaignConfig, cache: Path, progress: bool
) -> Any:
    """The behavioural-cloning ADS ``name`` as a driver (trained once, then cached)."""
    from .models import ADSDriver, TrainConfig, load_model, train_ads

    folder = cache / "ads" / f"{_tag(cfg)}-e{cfg.ads_epochs}"
    folder.mkdir(parents=True, exist_ok=True)
    try:
        model = load_model(name, folder)
    except FileNotFoundError:
        model, _ = train_ads(
            name, data, TrainConfig(epochs=cfg.ads_epochs), cache=folder, progress=progress
        )
    return ADSDriver(model, name)


def ensure_monitor(
    name: str, data: dict[str, np.ndarray], cfg: CampaignConfig, cache: Path, progress: bool
) -> Any:
    """DeepGuard's monitor for detector ``name``: the autoencoder (trained on nominal frames,
    calibration errors = out-of-fold errors of whole training tracks), an AR(m) filter fitted on
    that error series, and the spec's bands resolved by a Gamma calibration of the *filtered*
    nominal series (so that θ(FAR) is the false-alarm rate of the score actually compared)."""
    from deepguard.monitors import ARFilter, Monitor, calibrate, filter_series, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    folder = (
        cache
        / "monitors"
        / f"{_tag(cfg)}-e{cfg.detector_epochs}"
        / (f"{name}-h{cfg.ar_horizon}-{cfg.ar_mode}-far{cfg.threshold_far:g}")
    )
    try:
        return Monitor.load(folder)
    except Exception:  # noqa: BLE001 - missing or stale: train anew
        pass
    import torch

    detector = make_detector(
        name, epochs=cfg.detector_epochs, far=cfg.threshold_far, progress=progress
    )
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # training uses both cores; the loop runs single-threaded
    try:
        detector.fit(data["frames"], groups=data["track"])
    finally:
        torch.set_num_threads(threads)
    series = detector.val_errors_
    flt = ARFilter.fit(series, horizon=cfg.ar_horizon, mode=cfg.ar_mode)
    calibration = calibrate(filter_series(flt, series), far=cfg.threshold_far)
    spec = load_spec(shipped_spec_path(cfg.spec))
    monitor = Monitor(detector, spec, flt, calibration=calibration)
    monitor.save(folder)
    return monitor


def artifact_fingerprint(module: Any, *extra: Any) -> str:
    """sha256 (16 hex digits) of a torch module's state and of ``extra`` values (cut points,
    filter coefficients): what the cells of a campaign were computed with.

    >>> import torch
    >>> net = torch.nn.Linear(2, 1)
    >>> a = artifact_fingerprint(net, (0.1, 0.2))
    >>> a == artifact_fingerprint(net, (0.1, 0.2)), a == artifact_fingerprint(net, (0.1, 0.3))
    (True, False)
    """
    h = hashlib.sha256()
    for name, tensor in sorted(module.state_dict().items()):
        h.update(name.encode())
        h.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    h.update(repr(extra).encode())
    return h.hexdigest()[:16]


def _check_artifacts(out: Path, fingerprints: dict[str, str]) -> None:
    """Refuse to resume ``out`` with other trained artifacts than those its cells came from."""
    from .errors import TestbedError

    path = out / "artifacts.json"
    recorded = json.loads(path.read_text()) if path.is_file() else {}
    changed = sorted(k for k, v in fingerprints.items() if recorded.get(k, v) != v)
    if changed:
        raise TestbedError(
            f"{out} holds cells computed with other {', '.join(changed)} than the cache has now "
            "(retrained or another --cache): resume with the same cache, or use a fresh --out"
        )
    recorded.update(fingerprints)
    path.write_text(json.dumps(recorded, indent=1, sort_keys=True))


# --------------------------------------------------------------------------- runs
def _read_run(csv_path: Path) -> dict[str, np.ndarray]:
    import pandas as pd

    frame = pd.read_csv(csv_path)
    return {c: frame[c].to_numpy() for c in frame.columns}


def _drive_cell(
    store: CellStore,
    key: str,
    *,
    ads: str,
    driver: Any,
    setting: AnomalySetting | None,
    track: int,
    cfg: CampaignConfig,
    monitor: Any = None,
    enforcer: Any = None,
    save_frames: bool = False,
    detector: str = "",
    threshold: float | None = None,
) -> dict[str, Any]:
    from .anomalies import AnomalyConfig, Ramp
    from .loop import DriveConfig, drive

    if store.done(key):
        return store.summary(key)
    anomaly = AnomalyConfig(
        kind=setting.kind if setting else "none",
        ramp=Ramp(start=cfg.ramp_start, duration=cfg.ramp_steps, hi=setting.intensity)
        if setting
        else Ramp(),
        seed=track,
    )
    config = DriveConfig(
        model=ads,
        track=track,
        steps=cfg.steps,
        anomaly=anomaly,
        guarded=monitor is not None,
        spec=cfg.spec,
        save_frames=save_frames,
        detector=detector,
        threshold=threshold,
    )
    result = drive(
        config, driver, monitor=monitor, enforcer=enforcer, log=store.path(key) / "run.csv"
    )
    summary = {
        "misbehaviours": [m.step for m in result.misbehaviours],
        "crashes": result.crashes,
        "max_level": result.max_level,
        "handovers": result.handovers,
        "interventions": result.interventions,
        "seconds": result.seconds,
        "steps": result.steps,
    }
    store.mark(key, summary)
    return summary


def _drive_runs(
    store: CellStore, prefix: str, cfg: CampaignConfig, progress: bool, **drive: Any
) -> list[tuple[AnomalySetting | None, int, str]]:
    """Drive (or reuse) every run of ``cfg.runs`` under ``prefix``; (setting, track, key)."""
    from tqdm import tqdm

    keys = []
    for setting, track in tqdm(cfg.runs, desc=f"{prefix} runs", disable=not progress):
        key = f"{prefix}/{setting.label if setting else 'nominal'}/track{track}"
        _drive_cell(store, key, setting=setting, track=track, cfg=cfg, **drive)
        keys.append((setting, track, key))
    return keys


def _errors_cell(store: CellStore, key: str, run_key: str, scorer: Any) -> np.ndarray:
    """Raw per-frame errors of one detector on one recorded run (cached)."""
    path = store.root / key / "errors.npy"
    if store.done(key) and path.is_file():
        return np.load(path)
    with np.load(store.root / run_key / "run.frames.npz") as z:
        frames = z["frames"]
    errors = np.asarray(scorer(frames), dtype=np.float64)
    store.path(key)
    np.save(path, errors)
    store.mark(key, {"frames": int(len(errors))})
    return errors


def score_by_outcome(
    ads: str,
    detector: str,
    run_keys: list[tuple[AnomalySetting | None, int, str]],
    scores: dict[str, np.ndarray],
    flags: dict[str, np.ndarray],
    cuts: tuple[float, ...],
) -> list[dict[str, Any]]:
    """Per anomaly setting: how high DeepGuard's score got in the unguarded runs the ADS
    survived versus, in the runs where it misbehaved, before the first misbehaviour (a run
    that misbehaves in its first frame counts as misbehaved but has no score before it).

    This is what decides whether graded levels can spare the survivors: a guard can only let a
    car drive on through an anomaly the ADS copes with if such runs score below the runs that
    end in a misbehaviour.

    >>> s = AnomalySetting(kind="fog")
    >>> keys = [(s, 1, "a"), (s, 2, "b"), (None, 3, "c")]
    >>> scores = {"a": np.array([0.1, 0.5, 0.2]), "b": np.array([0.1, 0.9, 0.3]),
    ...           "c": np.zeros(3)}
    >>> flags = {"a": np.array([0, 0, 0], bool), "b": np.array([0, 0, 1], bool),
    ...          "c": np.zeros(3, bool)}
    >>> row, = score_by_outcome("dave2", "vae", keys, scores, flags, (0.3, 0.6))
    >>> row["runs"], row["misbehaved"], row["survived_max"], row["misbehaved_max_before"]
    (2, 1, 0.5, 0.9)
    >>> row["survived_above_top_band"]
    0
    """
    rows = []
    settings = sorted({s.label for s, _, _ in run_keys if s})
    for label in settings:
        keys = [k for s, _, k in run_keys if s and s.label == label]
        survived, failed = [], []
        for k in keys:
            onsets = np.flatnonzero(flags[k])
            if len(scores[k]) == 0:
                continue
            if len(onsets) == 0:
                survived.append(float(np.max(scores[k])))
            elif onsets[0] > 0:
                failed.append(float(np.max(scores[k][: onsets[0]])))
        rows.append(
            {
                "ads": ads,
                "detector": detector,
                "anomaly": label,
                "runs": len(keys),
                "misbehaved": len(keys) - len(survived),
                "survived_max": float(np.median(survived)) if survived else None,
                "misbehaved_max_before": float(np.median(failed)) if failed else None,
                "survived_above_top_band": int(sum(v >= cuts[-1] for v in survived)),
                "top_band": float(cuts[-1]),
            }
        )
    return rows


# --------------------------------------------------------------------------- prevention
def _distance_km(log: dict[str, np.ndarray], fps: float) -> float:
    return float(np.nansum(np.asarray(log["speed"], float)) / fps / 1000.0)


def _episodes(flags: np.ndarray) -> int:
    flags = np.asarray(flags, bool)
    return int(np.sum(flags & ~np.concatenate([[False], flags[:-1]])))


def edits_without_cause(log: dict[str, np.ndarray], recover_after: int) -> int:
    """Steps whose command was edited although no non-nominal verdict came since the last
    NOMINAL state (for L1/L2: within ``recover_after`` steps). Must be 0."""
    bad = 0
    last_alarm = -(10**9)
    since_nominal_alarm = False
    for i in range(len(log["state"])):
        state = str(log["state"][i])
        band = str(log["band"][i])
        if band not in ("N", "nan", ""):
            last_alarm, since_nominal_alarm = i, True
        if state == "NOMINAL":
            since_nominal_alarm = False
        if int(log["intervened"][i]) and str(log["mode"][i]) != "manual":
            latched = state in ("L3", "DISENGAGED")
            if not since_nominal_alarm and band in ("N", "nan", ""):
                bad += 1
            elif not latched and i - last_alarm > recover_after:
                bad += 1
    return bad


def prevention_row(
    cfg: CampaignConfig,
    ads: str,
    detector: str,
    unguarded: list[dict],
    guarded: list[dict],
    nominal_guarded: list[dict],
    predicted: list[bool],
    recover_after: int,
) -> dict[str, Any]:
    """Table 5 for one ADS × detector from paired unguarded / guarded runs.

    A misbehaviour of the unguarded run (at step m) counts as prevented when the guarded run
    has none within the anomaly window around m; it was prevented *by hand-over* when the
    guarded run stopped and handed over (DISENGAGED/MANUAL) in that stretch, *on the road*
    otherwise. Needless edits: anomalous runs that the unguarded ADS survived but where the
    guarded car was slowed or stopped (level ≥ 2).
    """
    half = cfg.protocol.frames(cfg.protocol.anomaly_seconds)
    n_events = prevented = on_road = handover = n_pred = 0
    survived = needless = 0
    uncaused = 0
    for u_log, g_log, pred in zip(unguarded, guarded, predicted):
        u_onsets = np.flatnonzero(np.asarray(u_log["misbehaviour"], int))
        g_onsets = np.flatnonzero(np.asarray(g_log["misbehaviour"], int))
        modes = np.asarray(g_log["mode"]).astype(str)
        levels = np.asarray(g_log["level"], int)
        uncaused += edits_without_cause(g_log, recover_after)
        if len(u_onsets) == 0:
            survived += 1
            needless += bool(np.any(levels >= 2))
            continue
        for m in u_onsets:
            n_events += 1
            if not pred:
                continue
            n_pred += 1
            lo, hi = max(0, m - half), m + half
            if np.any((g_onsets >= lo) & (g_onsets <= hi)):
                continue
            prevented += 1
            if np.any(np.isin(modes[lo : hi + 1], ("disengaged", "manual"))):
                handover += 1
            else:
                on_road += 1
    km = sum(_distance_km(log, cfg.protocol.fps) for log in nominal_guarded)
    interventions = sum(_episodes(np.asarray(log["intervened"], int)) for log in nominal_guarded)
    uncaused += sum(edits_without_cause(log, recover_after) for log in nominal_guarded)

    def pct(a: int, b: int) -> float:
        return 100.0 * a / b if b else float("nan")

    return {
        "ads": ads,
        "detector": detector,
        "misbehaviours": n_events,
        "predicted_pct": pct(n_pred, n_events),
        "prevented_pct": pct(prevented, n_pred),
        "prevented_on_road_pct": pct(on_road, n_pred),
        "prevented_by_handover_pct": pct(handover, n_pred),
        "not_prevented_pct": pct(n_pred - prevented, n_pred),
        "nominal_interventions_per_km": interventions / km if km else float("nan"),
        "nominal_km": km,
        "needless_edit_pct": pct(needless, survived),
        "edits_without_cause": uncaused,
    }


# --------------------------------------------------------------------------- the campaign
def run_campaign(
    cfg: CampaignConfig,
    out: str | os.PathLike[str],
    cache: str | os.PathLike[str] | None = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Run (or resume) a campaign; writes ``results.json``, ``report.md`` and plots to ``out``."""
    import torch

    from deepguard.enforcer import Enforcer, compile_spec
    from deepguard.monitors import WindowMax, filter_series
    from deepguard.specs import load_spec, shipped_spec_path

    from .data import cache_dir
    from .deeproad import DeepRoadValidator

    torch.set_num_threads(2)
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_path = cache_dir(cache)
    store = CellStore(out / "cells")
    (out / "campaign.json").write_text(cfg.model_dump_json(indent=1))
    spec = load_spec(shipped_spec_path(cfg.spec))
    automaton = compile_spec(spec)
    data = ensure_dataset(cfg, cache_path, progress)
    validator = (
        DeepRoadValidator(far=cfg.threshold_far).fit(data["frames"], groups=data["track"])
        if cfg.deeproad
        else None
    )
    table4: list[dict[str, Any]] = []
    table5: list[dict[str, Any]] = []
    curves: list[dict[str, Any]] = []
    outcomes: list[dict[str, Any]] = []
    series: dict[str, Any] = {}
    for ads in cfg.ads:
        driver = ensure_ads(ads, data, cfg, cache_path, progress)
        monitors = {d: ensure_monitor(d, data, cfg, cache_path, progress) for d in cfg.detectors}
        _check_artifacts(
            out,
            {
                f"ads {ads}": artifact_fingerprint(driver.model),
                **{
                    f"monitor {ads}/{d}": artifact_fingerprint(
                        m.detector.net_, m.bands.cuts, getattr(m.filter, "coefs", None)
                    )
                    for d, m in monitors.items()
                },
            },
        )
        run_keys = _drive_runs(
            store, f"unguarded/{ads}", cfg, progress, ads=ads, driver=driver, save_frames=True
        )
        logs = {key: _read_run(store.root / key / "run.csv") for _, _, key in run_keys}
        flags = {key: np.asarray(logs[key]["misbehaviour"], int).astype(bool) for key in logs}
        scorers: dict[str, tuple[Any, float, float]] = {}
        dg_scores: dict[str, dict[str, np.ndarray]] = {}
        for name, mon in monitors.items():
            scorers[name] = (
                mon.detector.decision_function,
                mon.bands.cuts[0],
                float(mon.detector.threshold_),
            )
        if validator is not None:
            scorers["deeproad"] = (
                validator.decision_function,
                float(validator.threshold_),
                float(validator.threshold_),
            )
        for name, (scorer, theta_dg, theta_so) in scorers.items():
            errors = {
                key: _errors_cell(store, f"errors/{ads}/{name}/{key}", key, scorer)
                for _, _, key in run_keys
            }
            approaches: dict[str, tuple[dict[str, np.ndarray], float]] = {}
            if name == "deeproad":
                approaches["DeepRoad"] = (errors, theta_dg)
            else:
                flt = monitors[name].filter
                dg_scores[name] = {k: filter_series(flt, e) for k, e in errors.items()}
                outcomes += score_by_outcome(
                    ads, name, run_keys, dg_scores[name], flags, monitors[name].bands.cuts
                )
                approaches["DeepGuard"] = (dg_scores[name], theta_dg)
                approaches["SelfOracle"] = (
                    {
                        k: filter_series(WindowMax(cfg.selforacle_window), e)
                        for k, e in errors.items()
                    },
                    theta_so,
                )
            for approach, (scores, theta) in approaches.items():
                anomalous = [RunTrace(scores[k], flags[k]) for s, _, k in run_keys if s]
                nominal = [RunTrace(scores[k], flags[k]) for s, _, k in run_keys if not s]
                m = evaluate(anomalous, nominal, theta, cfg.protocol)
                per_frame = frame_metrics(anomalous, nominal, theta, cfg.protocol)
                table4.append(
                    {
                        "approach": approach,
                        "ads": ads,
                        "detector": name,
                        "threshold": theta,
                        **m.as_row(),
                        "auc_prc_frames": per_frame.auc_prc,
                    }
                )
                for row in ttm_curve(anomalous, nominal, theta, cfg.protocol):
                    curves.append({"approach": approach, "ads": ads, "detector": name, **row})
                first = next(k for s, _, k in run_keys if s)
                series[f"{approach}/{ads}/{name}"] = {
                    "run": first,
                    "scores": scores[first].tolist(),
                    "threshold": theta,
                    "misbehaviour": np.flatnonzero(flags[first]).tolist(),
                }
        if not cfg.guarded:
            continue
        guarded_dets = cfg.guarded_detectors if cfg.guarded_detectors is not None else cfg.detectors
        for name in guarded_dets:
            monitor = monitors[name]
            enforcer = Enforcer(automaton, bands=monitor.bands)
            g_keys = _drive_runs(
                store,
                f"guarded/{ads}/{name}",
                cfg,
                progress,
                ads=ads,
                driver=driver,
                monitor=monitor,
                enforcer=enforcer,
                detector=name,
                threshold=monitor.bands.cuts[0],
            )
            g_logs = {(s, t): _read_run(store.root / k / "run.csv") for s, t, k in g_keys}
            theta = monitor.bands.cuts[0]  # DeepGuard's Table 4 threshold for this detector
            predicted = [bool(np.any(dg_scores[name][k] >= theta)) for s, _, k in run_keys if s]
            unguarded = [logs[k] for s, _, k in run_keys if s]
            guarded = [g_logs[(s, t)] for s, t, _ in run_keys if s]
            nominal_guarded = [g_logs[(s, t)] for s, t, _ in run_keys if not s]
            table5.append(
                prevention_row(
                    cfg,
                    ads,
                    name,
                    unguarded,
                    guarded,
                    nominal_guarded,
                    predicted,
                    spec.timing.recover_after,
                )
            )
            first = next((s, t) for s, t, _ in run_keys if s)
            g = g_logs[first]
            series[f"guarded/{ads}/{name}"] = {
                "scores": np.nan_to_num(np.asarray(g["score"], float)).tolist(),
                "level": np.asarray(g["level"], int).tolist(),
                "mode": np.asarray(g["mode"]).astype(str).tolist(),
                "cuts": list(monitor.bands.cuts),
            }
    results = {
        "table4": table4,
        "table5": table5,
        "ttm": curves,
        "score_by_outcome": outcomes,
        "meta": _meta(cfg, time.perf_counter() - t0),
    }
    (out / "results.json").write_text(json.dumps(_finite(results), indent=1))
    from .report import write_report

    write_report(results, series, out)
    return results


#: The keys every ``results.json`` carries (issue 5), per table row and in ``meta``.
RESULT_KEYS: dict[str, tuple[str, ...]] = {
    "table4": (
        "approach", "ads", "detector", "auc_prc", "auc_prc_frames", "tp", "fp", "tn", "fn",
        "tpr", "fpr", "f1", "precision",
    ),
    "table5": (
        "ads", "detector", "predicted_pct", "prevented_pct", "prevented_on_road_pct",
        "prevented_by_handover_pct", "not_prevented_pct", "nominal_interventions_per_km",
        "needless_edit_pct",
    ),
    "meta": (
        "train_tracks", "test_tracks", "anomalies", "fps", "threshold_far", "seconds", "versions",
    ),
}  # fmt: skip


def missing_result_keys(results: dict[str, Any]) -> list[str]:
    """What a ``results.json`` lacks of :data:`RESULT_KEYS` (empty: complete).

    >>> missing_result_keys({"table4": [{"approach": "DeepGuard"}], "table5": [], "meta": {}})[:2]
    ['table4[0].ads', 'table4[0].detector']
    """
    missing: list[str] = []
    for table in ("table4", "table5"):
        if table not in results:
            missing.append(table)
        for i, row in enumerate(results.get(table) or []):
            missing += [f"{table}[{i}].{k}" for k in RESULT_KEYS[table] if k not in row]
    meta = results.get("meta") or {}
    return missing + [f"meta.{k}" for k in RESULT_KEYS["meta"] if k not in meta]


def _finite(obj: Any) -> Any:
    """JSON has no NaN: write null instead."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_finite(v) for v in obj]
    return obj


def _meta(cfg: CampaignConfig, seconds: float) -> dict[str, Any]:
    import platform
    from importlib.metadata import version

    def v(name: str) -> str:
        try:
            return version(name)
        except Exception:  # noqa: BLE001
            return "?"

    return {
        "campaign": cfg.name,
        "train_tracks": list(cfg.train_tracks),
        "test_tracks": list(cfg.test_tracks),
        "anomalies": [a.label for a in cfg.anomalies],
        "fps": cfg.protocol.fps,
        "threshold_far": cfg.threshold_far,
        "protocol": cfg.protocol.model_dump(),
        "seconds": seconds,
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs",
        "versions": {
            n: v(n)
            for n in ("deepguard-rt", "torch", "gymnasium", "numpy", "statsmodels", "scikit-learn")
        },
        "deeproad_features": "down-sampled pixels 24x24x3 + PCA(50) + mean distance to 5-NN "
        "(VGG19 cannot be fetched here)",
    }
