"""The end-to-end evaluation: ``deepguard demo`` and ``deepguard evaluate`` (paper Tables 4-5).

One campaign (:class:`~.config.CampaignConfig`) = train (or reuse) the ADS models and detectors
(:mod:`.artifacts`), drive unguarded runs on unseen tracks with ramped anomalies plus nominal
runs, frames recorded (:mod:`.runs`), score the **same recorded frames** with every approach
side by side — DeepGuard (AR-filtered score), SelfOracle (window maximum over raw losses, as its
code does), DeepRoad-style input validation — for the window-protocol metrics (Table 4) and the
time-to-misbehaviour curve, then drive the same seeds and ramps guarded by each DeepGuard monitor
(Table 5, :mod:`.tables`), and write ``results.json`` (:class:`~.results.CampaignResults`),
``report.md`` and plots (:mod:`.report`). Every finished run ("cell") is stored as it completes
(:mod:`.cells`): a killed campaign restarted with the same command redoes none of them. The
driving cells are independent: once the artifacts are built, an executor (:mod:`.executors`:
this process, a local process pool, or a Ray cluster) drives them, with the same results.

The campaign's definitions are importable from here too (``CampaignConfig``, ``load_campaign``,
``demo_config``, ``quick_demo_config``; they live in :mod:`.config`).

>>> CampaignConfig().ads
('dave2',)
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .artifacts import ensure_ads, ensure_dataset, ensure_monitor
from .cells import CellStore, artifact_fingerprints, check_artifacts
from .config import AnomalySetting, CampaignConfig, demo_config, load_campaign, quick_demo_config
from .executors import Executor, SerialExecutor, WorkerContext, drive_cells
from .report import GuardedTrace, write_report
from .results import (
    Approach,
    CampaignResults,
    OutcomeRow,
    PredictionRow,
    PreventionRow,
    TTMRow,
    campaign_meta,
)
from .runs import CellRunner, RecordedRun, campaign_cells, errors_cell, read_logs, run_set
from .tables import prediction_rows, prevention_row, score_by_outcome

if TYPE_CHECKING:
    from deepguard.monitors import Monitor

    from .deeproad import DeepRoadValidator
    from .models import ADSDriver

__all__ = [
    "AnomalySetting",
    "CampaignConfig",
    "CampaignResults",
    "demo_config",
    "load_campaign",
    "quick_demo_config",
    "run_campaign",
]


@dataclass
class _Campaign:
    """One invocation of :func:`run_campaign`: its config, store, compiled spec and the rows
    gathered so far (in the order they go into the results)."""

    cfg: CampaignConfig
    store: CellStore
    automaton: Any
    recover_after: int
    progress: bool
    table4: list[PredictionRow] = field(default_factory=list)
    table5: list[PreventionRow] = field(default_factory=list)
    ttm: list[TTMRow] = field(default_factory=list)
    outcomes: list[OutcomeRow] = field(default_factory=list)
    traces: dict[tuple[str, str], GuardedTrace] = field(default_factory=dict)

    def results(self, seconds: float) -> CampaignResults:
        """The results gathered, for a campaign that took ``seconds``."""
        return CampaignResults(
            table4=tuple(self.table4),
            table5=tuple(self.table5),
            ttm=tuple(self.ttm),
            score_by_outcome=tuple(self.outcomes),
            meta=campaign_meta(self.cfg, seconds),
        )


@dataclass(frozen=True)
class _Unguarded:
    """One ADS's unguarded run set: the runs, their logs and misbehaviour flags by cell key."""

    ads: str
    runs: list[RecordedRun]
    logs: dict[str, dict[str, np.ndarray]]
    flags: dict[str, np.ndarray]


@dataclass(frozen=True)
class _Artifacts:
    """What the cells of a campaign are driven and scored with, built (or loaded) once in the
    driver process: the dataset, the DeepRoad validator, the ADS drivers and the monitors."""

    data: dict[str, np.ndarray]
    validator: DeepRoadValidator | None
    drivers: dict[str, ADSDriver]
    monitors: dict[str, Monitor]

    def fingerprints(self) -> dict[str, str]:
        """What the cells are computed with (``artifacts.json``)."""
        prints: dict[str, str] = {}
        for ads, driver in self.drivers.items():
            prints.update(artifact_fingerprints(ads, driver, self.monitors))
        return prints


def run_campaign(
    cfg: CampaignConfig,
    out: str | os.PathLike[str],
    cache: str | os.PathLike[str] | None = None,
    progress: bool = True,
    executor: Executor | None = None,
) -> CampaignResults:
    """Run (or resume) a campaign; writes ``results.json``, ``report.md`` and plots to ``out``
    and returns the results (:class:`CampaignResults`, which is ``results.json``). The
    artifacts are built here first; then ``executor`` (:mod:`.executors`; default: this
    process, serially) drives the cells not done yet; the scoring and the tables follow here."""
    import torch

    from deepguard.enforcer import compile_spec
    from deepguard.specs import load_spec, shipped_spec_path

    from .data import cache_dir

    torch.set_num_threads(2)
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_path = cache_dir(cache)
    store = CellStore(out / "cells")
    (out / "campaign.json").write_text(cfg.model_dump_json(indent=1))
    spec = load_spec(shipped_spec_path(cfg.spec))
    campaign = _Campaign(cfg, store, compile_spec(spec), spec.timing.recover_after, progress)
    arts = _artifacts(cfg, cache_path, progress)
    torch.set_num_threads(1)  # the cells and their scoring are single-threaded, as ADSDriver sets
    prints = arts.fingerprints()
    check_artifacts(out, prints)
    guarding = {name: arts.monitors[name] for name in cfg.guarded_by}
    runner = CellRunner(cfg, store, arts.drivers, guarding, campaign.automaton)
    context = WorkerContext(cfg, store.root, cache_path, prints)
    drive_cells(executor or SerialExecutor(), campaign_cells(cfg), runner, context, progress)
    for ads in cfg.ads:
        runs = run_set(cfg, f"unguarded/{ads}")
        logs = read_logs(store, runs)
        flags = {k: np.asarray(log["misbehaviour"], int).astype(bool) for k, log in logs.items()}
        unguarded = _Unguarded(ads, runs, logs, flags)
        dg_scores = _score_unguarded(campaign, unguarded, arts.monitors, arts.validator)
        for name in cfg.guarded_by:
            _guarded(campaign, unguarded, name, arts.monitors[name], dg_scores[name])
    results = campaign.results(time.perf_counter() - t0)
    results.write(out / "results.json")
    write_report(results, campaign.traces, out)
    return results


def _artifacts(cfg: CampaignConfig, cache: Path, progress: bool) -> _Artifacts:
    """Build (or load from ``cache``) every artifact of the campaign, in the driver process."""
    from .deeproad import DeepRoadValidator

    data = ensure_dataset(cfg, cache, progress)
    validator = (
        DeepRoadValidator(far=cfg.threshold_far).fit(data["frames"], groups=data["track"])
        if cfg.deeproad
        else None
    )
    drivers = {ads: ensure_ads(ads, data, cfg, cache, progress) for ads in cfg.ads}
    monitors = {d: ensure_monitor(d, data, cfg, cache, progress) for d in cfg.detectors}
    return _Artifacts(data, validator, drivers, monitors)


def _scorers(
    monitors: dict[str, Monitor], validator: DeepRoadValidator | None
) -> dict[str, tuple[Any, float, float]]:
    """Per detector (and DeepRoad): the raw per-frame scorer, DeepGuard's θ (the monitor's
    first cut point; DeepRoad's own θ) and SelfOracle's θ (the raw-error Gamma fit)."""
    scorers: dict[str, tuple[Any, float, float]] = {}
    for name, mon in monitors.items():
        scorers[name] = (
            mon.detector.decision_function,
            mon.bands.cuts[0],
            float(mon.detector.threshold_),
        )
    if validator is not None:
        theta = float(validator.threshold_)
        scorers["deeproad"] = (validator.decision_function, theta, theta)
    return scorers


def _score_unguarded(
    campaign: _Campaign,
    unguarded: _Unguarded,
    monitors: dict[str, Monitor],
    validator: DeepRoadValidator | None,
) -> dict[str, dict[str, np.ndarray]]:
    """Table 4, the TTM curves and the score-by-outcome rows of one ADS's unguarded runs;
    returns DeepGuard's filtered scores per detector (by cell key)."""
    from deepguard.monitors import WindowMax, filter_series

    ads, runs, flags = unguarded.ads, unguarded.runs, unguarded.flags
    dg_scores: dict[str, dict[str, np.ndarray]] = {}
    for name, (scorer, theta_dg, theta_so) in _scorers(monitors, validator).items():
        errors = {
            r.key: errors_cell(campaign.store, f"errors/{ads}/{name}/{r.key}", r, scorer)
            for r in runs
        }
        approaches: dict[Approach, tuple[dict[str, np.ndarray], float]] = {}
        if name == "deeproad":
            approaches["DeepRoad"] = (errors, theta_dg)
        else:
            flt = monitors[name].filter
            dg_scores[name] = {k: filter_series(flt, e) for k, e in errors.items()}
            campaign.outcomes += score_by_outcome(
                ads, name, runs, dg_scores[name], flags, monitors[name].bands.cuts
            )
            approaches["DeepGuard"] = (dg_scores[name], theta_dg)
            window = WindowMax(campaign.cfg.selforacle_window)
            approaches["SelfOracle"] = (
                {k: filter_series(window, e) for k, e in errors.items()},
                theta_so,
            )
        for approach, (scores, theta) in approaches.items():
            row, curve = prediction_rows(
                approach, ads, name, runs, scores, flags, theta, campaign.cfg.protocol
            )
            campaign.table4.append(row)
            campaign.ttm += curve
    return dg_scores


def _guarded(
    campaign: _Campaign,
    unguarded: _Unguarded,
    name: str,
    monitor: Monitor,
    dg_scores: dict[str, np.ndarray],
) -> None:
    """The runs of one ADS guarded by detector ``name``'s monitor (driven by then): its
    Table 5 row and the guarded trace of the first anomalous run (for the score-and-level
    plot)."""
    ads, runs = unguarded.ads, unguarded.runs
    theta = monitor.bands.cuts[0]  # DeepGuard's Table 4 threshold for this detector
    g_runs = run_set(campaign.cfg, f"guarded/{ads}/{name}")
    g_logs = read_logs(campaign.store, g_runs)
    paired = {(g.setting, g.track): g_logs[g.key] for g in g_runs}
    anomalous = [r for r in runs if r.setting]
    campaign.table5.append(
        prevention_row(
            campaign.cfg,
            ads,
            name,
            unguarded=[unguarded.logs[r.key] for r in anomalous],
            guarded=[paired[(r.setting, r.track)] for r in anomalous],
            nominal_guarded=[paired[(r.setting, r.track)] for r in runs if not r.setting],
            predicted=[bool(np.any(dg_scores[r.key] >= theta)) for r in anomalous],
            recover_after=campaign.recover_after,
        )
    )
    if anomalous:
        first = paired[(anomalous[0].setting, anomalous[0].track)]
        campaign.traces[(ads, name)] = GuardedTrace(
            scores=np.nan_to_num(np.asarray(first["score"], float)).tolist(),
            level=np.asarray(first["level"], int).tolist(),
            mode=np.asarray(first["mode"]).astype(str).tolist(),
            cuts=tuple(monitor.bands.cuts),
        )
