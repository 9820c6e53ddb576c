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
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .artifacts import CampaignArtifacts, campaign_artifacts
from .campaign_progress import Stages, gamma_fit_summary
from .cells import CellStore, check_artifacts
from .config import AnomalySetting, CampaignConfig, demo_config, load_campaign, quick_demo_config
from .executors import Executor, SerialExecutor, WorkerContext, drive_cells
from .frontier import OperatingPoint, frontier_points, frontier_row, frontier_runs
from .guard_builder import GuardMonitors, build_guard
from .guards import GuardPlan, load_guards
from .report import GuardedTrace, write_report
from .report_traces import guarded_trace
from .results import (
    Approach,
    CampaignResults,
    FrontierRow,
    OutcomeRow,
    PredictionRow,
    PreventionRow,
    SurvivalRow,
    SurvivorRow,
    TTMRow,
    campaign_meta,
)
from .runs import (
    CellRunner,
    RecordedRun,
    campaign_cells,
    errors_cell,
    guarded_prefix,
    read_logs,
    run_set,
)
from .survival import replay_runs, score_signals
from .tables import (
    PreventionCriteria,
    PreventionRuns,
    ScoredRuns,
    prediction_rows,
    prevention_row,
    prevention_rows_per_anomaly,
    score_by_outcome,
    survival_rows,
    survivor_rows,
)

if TYPE_CHECKING:
    from deepguard.monitors import Monitor

    from .deeproad import DeepRoadValidator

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
    guards: dict[str, GuardPlan]
    paper: Any
    progress: bool
    #: the frontier's operating points by plan name, point 1 (the guard itself) included
    points: dict[str, OperatingPoint] = field(default_factory=dict)
    table4: list[PredictionRow] = field(default_factory=list)
    table5: list[PreventionRow] = field(default_factory=list)
    survival: list[SurvivalRow] = field(default_factory=list)
    survivors: list[SurvivorRow] = field(default_factory=list)
    ttm: list[TTMRow] = field(default_factory=list)
    outcomes: list[OutcomeRow] = field(default_factory=list)
    frontier: list[FrontierRow] = field(default_factory=list)
    traces: dict[tuple[str, str], GuardedTrace] = field(default_factory=dict)

    def results(self, seconds: float) -> CampaignResults:
        """The results gathered, for a campaign that took ``seconds``."""
        return CampaignResults(
            table4=tuple(self.table4),
            table5=tuple(self.table5),
            ttm=tuple(self.ttm),
            score_by_outcome=tuple(self.outcomes),
            survival=tuple(self.survival),
            survivors=tuple(self.survivors),
            frontier=tuple(self.frontier),
            meta=campaign_meta(
                self.cfg,
                seconds,
                near_miss_cte=near_miss_cte(self.paper),
                unproved_guards={n: g.unproved for n, g in self.guards.items() if g.unproved},
            ),
        )


@dataclass(frozen=True)
class _Unguarded:
    """One ADS's unguarded run set: the runs, their logs and misbehaviour flags by cell key."""

    ads: str
    runs: list[RecordedRun]
    logs: dict[str, dict[str, np.ndarray]]
    flags: dict[str, np.ndarray]

    @property
    def survived(self) -> dict[str, bool]:
        """Whether the ADS survived each run (no misbehaviour at all), by cell key."""
        return {k: not bool(np.any(f)) for k, f in self.flags.items()}


def _warn_unproved(guards: dict[str, GuardPlan]) -> None:
    """One line on stderr for each guard run although it does not prove (allow_unproved)."""
    for name, plan in guards.items():
        if plan.unproved:
            print(
                f"warning: guard {name!r} is not proved ({plan.unproved}); it runs because "
                "the campaign allows unproved guards",
                file=sys.stderr,
            )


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

    from deepguard.specs import load_spec, shipped_spec_path

    from .data import cache_dir

    torch.set_num_threads(2)
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cache_path = cache_dir(cache)
    store = CellStore(out / cells_folder(cfg))
    (out / "campaign.json").write_text(cfg.model_dump_json(indent=1))
    # a bad guard spec, or one that does not prove, fails before any training
    guards = load_guards(cfg.guard_refs, allow_unproved=cfg.allow_unproved)
    _warn_unproved(guards)
    points = frontier_points(cfg, guards)
    driven = {**guards, **{name: op.plan for name, op in points.items()}}
    paper = load_spec(shipped_spec_path(cfg.spec))  # its requirements judge every run
    campaign = _Campaign(cfg, store, guards, paper, progress, _with_guards(points, guards))
    stages = Stages(4, progress)
    with gamma_fit_summary():  # the poor Gamma fits of the run: one line at its end
        stages.start(
            "artifacts",
            f"dataset, {len(cfg.ads)} ADS, {len(cfg.detectors)} detector(s), calibration "
            f"drives (cached in {cache_path}: minutes the first time, seconds after)",
        )
        arts = campaign_artifacts(cfg, cache_path, progress, driven)
        stages.done()
        torch.set_num_threads(1)  # the cells and their scoring are single-threaded, as ADSDriver
        prints = arts.fingerprints(driven)
        check_artifacts(out, prints)
        guarding = {name: arts.monitors[name] for name in cfg.guarded_by}
        runner = CellRunner(cfg, store, arts.drivers, guarding, driven, arts.signals)
        context = WorkerContext(cfg, store.root, cache_path, prints, driven)
        cells = campaign_cells(cfg, tuple(guards), tuple(points))
        stages.start("driving", f"{len(cells)} runs (cells; the bar estimates the time left)")
        drive_cells(executor or SerialExecutor(), cells, runner, context, progress)
        stages.done()
        _score_all(campaign, stages, arts)
        stages.start("report", "results.json, report.md and plots")
        results = campaign.results(time.perf_counter() - t0)
        results.write(out / "results.json")
        write_report(results, campaign.traces, out)
        stages.done()
    return results


def _score_all(campaign: _Campaign, stages: Stages, arts: CampaignArtifacts) -> None:
    """Stage 3: score the recorded frames of every ADS's unguarded runs with every approach,
    replay and tabulate every guard (a bar over these units, with the time left)."""
    cfg, guards = campaign.cfg, campaign.guards
    points = [op for op in campaign.points.values() if op.plan.name not in guards]
    units = len(cfg.ads) * (2 + len(cfg.guarded_by) * (2 * len(guards) + len(points)))
    stages.start("scoring", f"detectors, signals and guards on the recorded frames ({units} steps)")
    with stages.bar(units, "scoring") as bar:
        for ads in cfg.ads:
            runs = run_set(cfg, f"unguarded/{ads}")
            logs = read_logs(campaign.store, runs)
            flags = {k: np.asarray(v["misbehaviour"], int).astype(bool) for k, v in logs.items()}
            unguarded = _Unguarded(ads, runs, logs, flags)
            campaign.survivors += survivor_rows(
                ads, runs, flags, cfg.ramp_start, cfg.ramp_steps, cfg.steps
            )
            bar.set_postfix_str(f"{ads}: detectors")
            dg_scores = _score_unguarded(campaign, unguarded, arts.monitors, arts.validator)
            bar.update()
            stage = _signals_alone(campaign, unguarded, arts)
            bar.update()
            for name in cfg.guarded_by:
                scores = {**stage, "novelty": dg_scores[name]}
                replayed: dict[str, dict[str, np.ndarray]] = {}
                for plan in guards.values():
                    bar.set_postfix_str(f"{ads}: {plan.name} with {name}")
                    levels, bands = _replay(campaign, unguarded, plan, name, arts, scores)
                    _guarded(campaign, unguarded, plan, name, bands, levels)
                    replayed[plan.name] = levels
                    bar.update(2)
                for op in campaign.points.values():
                    bar.set_postfix_str(f"{ads}: {op.plan.name} with {name}")
                    levels = replayed.get(op.plan.name)
                    if levels is None:
                        levels = _replay_levels(unguarded, op.plan, name, arts, scores)[0]
                        bar.update()
                    campaign.frontier.append(_point_row(campaign, unguarded, op, name, levels))
    stages.done()


def cells_folder(cfg: CampaignConfig) -> str:
    """The store's folder under the output folder: ``cells``, or ``cells-<backend>`` for a
    campaign whose camera monitors score on another backend than torch (its runs and errors
    are its own, never mixed with the reference's).

    >>> from deepguard.testbed.config import quick_demo_config
    >>> cells_folder(quick_demo_config().model_copy(update={"monitor_backend": "onnx-int8"}))
    'cells-onnx-int8'
    """
    return "cells" if cfg.monitor_backend == "torch" else f"cells-{cfg.monitor_backend}"


def near_miss_cte(paper: Any) -> float:
    """A survivor is a *near miss* when its unguarded |cross-track error| reached this: 2/3 of
    SR1's bound (2 m of 3 m in the paper spec)."""
    return 2.0 * float(paper.requirements["SR1"].max_cross_track_error) / 3.0


def _scorers(
    monitors: dict[str, Monitor], validator: DeepRoadValidator | None
) -> dict[str, tuple[Any, float, float]]:
    """Per detector (and DeepRoad): the raw per-frame scorer, DeepGuard's θ (the monitor's
    first cut point; DeepRoad's own θ) and SelfOracle's θ (the raw-error Gamma fit)."""
    scorers: dict[str, tuple[Any, float, float]] = {}
    for name, mon in monitors.items():
        scorers[name] = (
            mon.errors,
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
            scored = ScoredRuns(runs, scores, flags)
            row, curve = prediction_rows(approach, ads, name, scored, theta, campaign.cfg.protocol)
            campaign.table4.append(row)
            campaign.ttm += curve
            campaign.survival += survival_rows(
                approach, ads, name, scored, theta, campaign.cfg.protocol
            )
    return dg_scores


def _signals_alone(
    campaign: _Campaign, unguarded: _Unguarded, arts: CampaignArtifacts
) -> dict[str, dict[str, np.ndarray]]:
    """Every testbed signal the guards or the survival table read (novelty aside), scored
    along each unguarded run; the survival rows of each signal of ``survival_signals`` alone at
    its θ(FAR). Returns the scores by signal, then cell key."""
    ads, runs = unguarded.ads, unguarded.runs
    alone = arts.alone[ads]
    # a signal's scores do not depend on its bands: one scoring per signal
    monitors = {n: m for guard in arts.signals[ads].values() for n, m in guard.items()}
    monitors.update(alone)
    scores = score_signals(campaign.store, ads, runs, unguarded.logs, monitors)
    for name, mon in alone.items():
        campaign.survival += survival_rows(
            name,
            ads,
            "",
            ScoredRuns(runs, scores[name], unguarded.flags),
            float(mon.bands.cuts[0]),
            campaign.cfg.protocol,
        )
    return scores


def _replay(
    campaign: _Campaign,
    unguarded: _Unguarded,
    plan: GuardPlan,
    detector: str,
    arts: CampaignArtifacts,
    scores: dict[str, dict[str, np.ndarray]],
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """The guard replayed open loop along each unguarded run (its per-step level) and its
    survival rows (alarm: the stop level). Returns the levels by cell key and every signal's
    resolved bands (the guarded cells' guards are built alike, :func:`build_guard`)."""
    levels, bands = _replay_levels(unguarded, plan, detector, arts, scores)
    campaign.survival += survival_rows(
        f"guard:{plan.name}",
        unguarded.ads,
        detector,
        ScoredRuns(unguarded.runs, levels, unguarded.flags),
        float(plan.stop_level),
        campaign.cfg.protocol,
    )
    return levels, bands


def _replay_levels(
    unguarded: _Unguarded,
    plan: GuardPlan,
    detector: str,
    arts: CampaignArtifacts,
    scores: dict[str, dict[str, np.ndarray]],
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """``plan`` replayed open loop along each unguarded run: its per-step level by cell key,
    and every signal's resolved bands."""
    calibrated = arts.signals[unguarded.ads].get(plan.name, {})
    guard = build_guard(plan, GuardMonitors(arts.monitors[detector], calibrated))
    levels = replay_runs(plan, guard.enforcer, unguarded.runs, unguarded.logs, scores)
    return levels, guard.enforcer.bands


def _guarded(
    campaign: _Campaign,
    unguarded: _Unguarded,
    plan: GuardPlan,
    name: str,
    bands: dict[str, Any],
    levels: dict[str, np.ndarray],
) -> None:
    """The runs of one ADS guarded by ``plan`` with detector ``name``'s monitor (driven by
    then): its Table 5 rows (all anomalies, then each one) and the guarded trace of the first
    anomalous run (for the score-and-level plot: every signal with its ``bands``). ``levels``:
    the guard replayed along the unguarded runs (a misbehaviour is *predicted* when the replay
    left the nominal level)."""
    cfg, ads, runs = campaign.cfg, unguarded.ads, unguarded.runs
    g_runs = run_set(cfg, guarded_prefix(ads, plan.name, name))
    paired, paired_runs = _paired(campaign, unguarded, runs, g_runs, levels)
    anomalous = [r for r in runs if r.setting]
    criteria = _criteria(campaign, plan)
    campaign.table5 += prevention_rows_per_anomaly(
        cfg,
        ads,
        name,
        paired_runs,
        criteria,
        labels=[r.setting.label for r in anomalous if r.setting],
    )
    if anomalous:
        run = anomalous[0]
        first = paired[(run.setting, run.track)]
        primary = plan.name == next(iter(campaign.guards))
        label = f"{run.setting.label if run.setting else 'nominal'}, track {run.track}"
        campaign.traces[(ads, name if primary else f"{name}-{plan.name}")] = guarded_trace(
            first, plan.spec, bands, detector=name, run=label
        )


def _criteria(campaign: _Campaign, plan: GuardPlan) -> PreventionCriteria:
    """How Table 5 judges the runs of ``plan``."""
    return PreventionCriteria(
        spec=plan.name,
        recover_after=plan.recover_after,
        near_miss_cte=near_miss_cte(campaign.paper),
        stop_speed=plan.spec.vehicle.stop_speed,
        latched_states=plan.latched_states,
    )


def _with_guards(
    points: dict[str, OperatingPoint], guards: dict[str, GuardPlan]
) -> dict[str, OperatingPoint]:
    """The frontier's points with point 1 of each frontier guard (the guard itself) first."""
    mine = dict.fromkeys(op.guard for op in points.values())
    ones = {g: OperatingPoint(g, 1.0, guards[g]) for g in mine}
    return {**ones, **points}


def _point_row(
    campaign: _Campaign,
    unguarded: _Unguarded,
    op: OperatingPoint,
    detector: str,
    levels: dict[str, np.ndarray],
) -> FrontierRow:
    """The frontier row of one operating point: Table 5's figures over every anomaly on the
    frontier's runs (``levels``: the point replayed along the unguarded runs)."""
    cfg, ads = campaign.cfg, unguarded.ads
    chosen = set(frontier_runs(cfg))
    runs = [r for r in unguarded.runs if (r.setting, r.track) in chosen]
    prefix = guarded_prefix(ads, op.plan.name, detector)
    g_runs = [g for g in run_set(cfg, prefix) if (g.setting, g.track) in chosen]
    paired_runs = _paired(campaign, unguarded, runs, g_runs, levels)[1]
    row = prevention_row(cfg, ads, detector, paired_runs, _criteria(campaign, op.plan))
    return frontier_row(op.guard, op.point, row)


def _paired(
    campaign: _Campaign,
    unguarded: _Unguarded,
    runs: list[RecordedRun],
    g_runs: list[RecordedRun],
    levels: dict[str, np.ndarray],
) -> tuple[dict[tuple[Any, int], Any], PreventionRuns]:
    """The guarded logs of ``g_runs`` by (anomaly, track), and Table 5's runs: ``runs``'
    anomalous ones unguarded and guarded (paired by anomaly and track), whether the guard's
    replay (``levels``) left level 0 along each, and the guarded nominal runs."""
    g_logs = read_logs(campaign.store, g_runs)
    paired = {(g.setting, g.track): g_logs[g.key] for g in g_runs}
    anomalous = [r for r in runs if r.setting]
    return paired, PreventionRuns(
        unguarded=[unguarded.logs[r.key] for r in anomalous],
        guarded=[paired[(r.setting, r.track)] for r in anomalous],
        predicted=[bool(np.any(levels[r.key] >= 1)) for r in anomalous],
        nominal_guarded=[paired[(r.setting, r.track)] for r in runs if not r.setting],
    )
