"""A highway campaign end to end (``deepguard evaluate --campaign FILE`` with ``environment:
highway``): build or load the artifacts, drive every run unguarded and guarded by every guard
on the unseen test seeds, score the unguarded runs offline, time the loop ratio, and write
``results.json`` and ``report.md``.
"""

from __future__ import annotations

import time
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from deepguard.testbed.prevention import guard_stops
from deepguard.testbed.runs import RecordedRun
from deepguard.testbed.tables import ScoredRuns, score_by_outcome, survivor_rows

from .ads import ADS_NAME
from .artifacts import build_artifacts
from .config import HighwayCampaign
from .env import ENV_ID
from .guards import NominalScores, build_highway_guard, load_highway_guard, signal_monitor
from .loop import RunSetup, RunTrace, drive_run
from .results import (
    PLACEHOLDER_ADS,
    HighwayMeta,
    HighwayResults,
    LoopRatioRow,
    as_highway,
    machine_and_versions,
)
from .scoring import camera_scores, replay_levels, signal_scores
from .tables import collision_rows, prevention_tables, survival_for, table4_for

__all__ = ["measure_loop_ratio", "run_highway_campaign"]

#: The signals scored alone in the survival rows (one cut at θ(FAR) of the nominal drives).
ALONE = ("ttc", "headway", "offset", "uncertainty")


def _say(progress: bool, text: str) -> None:
    if progress:
        print(text, flush=True)


def _runs(cfg: HighwayCampaign, prefix: str) -> list[RecordedRun]:
    return [
        RecordedRun(s, seed, f"{prefix}/{s.label if s else 'nominal'}/seed{seed}")
        for s, seed in cfg.runs
    ]


def measure_loop_ratio(
    cfg: HighwayCampaign, driver: Any, guard: Any, name: str, seed: int
) -> LoopRatioRow:
    """Steps/s of the unguarded and the guarded loop on a nominal run of ``seed``, in
    ``cfg.loop_ratio_pairs`` interleaved pairs; the ratio is the median of the pairs'."""
    setup = RunSetup(seed, None, cfg.ramp, cfg.loop_ratio_steps, env=cfg.env)
    pairs = []
    for _ in range(cfg.loop_ratio_pairs):
        u = drive_run(setup, driver)
        g = drive_run(setup, driver, guard)
        pairs.append((len(u.log["step"]) / u.seconds, len(g.log["step"]) / g.seconds))
    ratios = tuple(round(b / a, 4) for a, b in pairs)
    return LoopRatioRow(
        spec=name,
        pairs=len(pairs),
        steps=cfg.loop_ratio_steps,
        unguarded_steps_per_s=float(np.median([a for a, _ in pairs])),
        guarded_steps_per_s=float(np.median([b for _, b in pairs])),
        ratio=float(np.median(ratios)),
        ratios=ratios,
    )


def _drive_all(
    cfg: HighwayCampaign, driver: Any, runs: list[RecordedRun], guard: Any, keep: bool
) -> dict[str, RunTrace]:
    out = {}
    for r in runs:
        setup = RunSetup(r.track, r.setting, cfg.ramp, cfg.steps, env=cfg.env)
        out[r.key] = drive_run(setup, driver, guard, keep_inputs=keep)
    return out


def run_highway_campaign(
    cfg: HighwayCampaign, out: Path, cache: Path, progress: bool = True
) -> HighwayResults:
    """Run ``cfg`` (module doc); writes ``out/results.json`` and ``out/report.md``."""
    from .report import write_report

    t0 = time.perf_counter()
    out.mkdir(parents=True, exist_ok=True)
    fps = float(cfg.env.policy_hz)
    plans = {p.name: p for p in (load_highway_guard(ref, fps=fps) for ref in cfg.guards)}
    _say(progress, f"guards proved: {', '.join(plans)}")
    art = build_artifacts(cfg, cache, progress)
    stage = dict(art.seconds)
    nominal = NominalScores(art.model, art.nominal_observations, art.nominal_readings)
    guards = {n: build_highway_guard(p, art.camera, art.model, nominal) for n, p in plans.items()}

    t = time.perf_counter()
    runs = _runs(cfg, f"unguarded/{ADS_NAME}")
    unguarded = _drive_all(cfg, art.driver, runs, None, keep=True)
    stage["unguarded_runs"] = round(time.perf_counter() - t, 1)
    _say(progress, f"drove {len(runs)} unguarded runs in {stage['unguarded_runs']} s")
    guarded: dict[str, dict[str, RunTrace]] = {}
    for name, guard in guards.items():
        t = time.perf_counter()
        guarded[name] = _drive_all(cfg, art.driver, runs, guard, keep=False)
        stage[f"guarded_runs {name}"] = round(time.perf_counter() - t, 1)
        took = stage[f"guarded_runs {name}"]
        _say(progress, f"drove {len(runs)} runs guarded by {name} in {took} s")

    t = time.perf_counter()
    notes: list[str] = []
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        results = _tables(cfg, art, plans, guards, nominal, runs, unguarded, guarded, notes)
    notes += list(dict.fromkeys(f"{w.category.__name__}: {w.message}" for w in caught))
    stage["scoring"] = round(time.perf_counter() - t, 1)
    t = time.perf_counter()
    first = next(iter(plans))
    ratio = measure_loop_ratio(cfg, art.driver, guards[first], first, cfg.test_seeds[0])
    stage["loop_ratio"] = round(time.perf_counter() - t, 1)
    machine, versions = machine_and_versions()
    meta = HighwayMeta(
        campaign=cfg.name,
        environment="highway",
        env_id=ENV_ID,
        train_seeds=cfg.train_seeds,
        calibration_seeds=cfg.calibration_seeds,
        test_seeds=cfg.test_seeds,
        anomalies=tuple(a.label for a in cfg.anomalies),
        steps=cfg.steps,
        fps=cfg.protocol.fps,
        threshold_far=cfg.threshold_far,
        protocol=cfg.protocol,
        seconds=round(time.perf_counter() - t0, 1),
        stage_seconds=stage,
        machine=machine,
        versions=versions,
        near_miss_offset=_near_miss(plans),
        guards={n: p.source for n, p in plans.items()},
        notes=tuple(notes),
        signal_cuts={
            n: {s: tuple(float(c) for c in m.bands.cuts) for s, m in g[0].items()}
            for n, g in guards.items()
        },
    )
    final = HighwayResults(**results, loop_ratio=(ratio,), meta=meta)
    final.write(out / "results.json")
    write_report(final, out / "report.md")
    return final


def _near_miss(plans: dict[str, Any]) -> float:
    """2/3 of the smallest SR1 limit of the guards (as the CarRacing testbed's 2 m of 3 m)."""
    limits = [p.spec.requirements["SR1"].max_cross_track_error for p in plans.values()]
    return round(2.0 / 3.0 * min(limits), 3)


def _tables(
    cfg: HighwayCampaign,
    art: Any,
    plans: dict[str, Any],
    guards: dict[str, Any],
    nominal: NominalScores,
    runs: list[RecordedRun],
    unguarded: dict[str, RunTrace],
    guarded: dict[str, dict[str, RunTrace]],
    notes: list[str],
) -> dict[str, Any]:
    from deepguard.testbed.deeproad import DeepRoadValidator

    protocol, ads = cfg.protocol, ADS_NAME
    flags = {k: np.asarray(t.log["misbehaviour"], bool) for k, t in unguarded.items()}
    from deepguard.specs import CalibrationError

    try:
        # repeated frames (an empty road looks the same on every seed) are one training point
        _, first = np.unique(
            art.train_frames.reshape(len(art.train_frames), -1), axis=0, return_index=True
        )
        keep = np.sort(first)
        validator: Any = DeepRoadValidator(far=cfg.threshold_far).fit(
            np.repeat(art.train_frames[keep], 3, -1), groups=art.train_groups[keep]
        )
    except CalibrationError as exc:  # e.g. repeated frames: distances of 0
        validator = None
        notes.append(f"DeepRoad left out: its calibration failed ({exc})")
    per_run = {
        k: camera_scores(art.camera, validator, t.observations, cfg.selforacle_window)
        for k, t in unguarded.items()
    }
    thetas = {
        "DeepGuard": float(art.camera.bands.cuts[0]),
        "SelfOracle": float(art.camera.detector.threshold_),
    }
    if validator is not None:
        thetas["DeepRoad"] = float(validator.threshold_)
    table4, ttm, survival = [], [], []
    for approach, theta in thetas.items():
        scored = ScoredRuns(runs, {k: s[approach] for k, s in per_run.items()}, flags)
        row, curve = table4_for(approach, ads, cfg.detector, scored, theta, protocol)
        table4.append(row)
        ttm += curve
        survival += survival_for(approach, ads, cfg.detector, scored, theta, protocol)
    dg = {k: s["DeepGuard"] for k, s in per_run.items()}
    outcome = score_by_outcome(
        PLACEHOLDER_ADS, cfg.detector, runs, dg, flags, art.camera.bands.cuts
    )
    from deepguard.specs import Signal

    one_cut = Signal(scale="far", cuts={"B1": cfg.threshold_far})
    for name in ALONE:
        mon = signal_monitor(name, one_cut, art.model, nominal)
        scores = {
            k: signal_scores(mon, name, t.observations, t.readings) for k, t in unguarded.items()
        }
        theta = float(mon.bands.cuts[0])
        survival += survival_for(name, ads, "", ScoredRuns(runs, scores, flags), theta, protocol)

    table5, table5_collisions, collisions = [], [], []
    near = _near_miss(plans)
    for name, plan in plans.items():
        monitors, enforcer = guards[name]
        banded = {s: m for s, m in monitors.items() if s != "novelty"}
        banded = {s: getattr(m, "monitor", m) for s, m in banded.items()}  # OnReading's own
        levels = {}
        for k, t in unguarded.items():
            scores = {s: signal_scores(m, s, t.observations, t.readings) for s, m in banded.items()}
            if "novelty" in monitors:
                frames = np.asarray([o["camera"][..., 1:2] for o in t.observations])
                scores["novelty"] = np.asarray(
                    monitors["novelty"].monitor.score_batch(frames).scores
                )
            levels[k] = replay_levels(enforcer, scores, t.commands, t.log["speed"])
        stop = float(plan.stop_level)
        scored = ScoredRuns(runs, levels, flags)
        survival += survival_for(f"guard:{name}", ads, "", scored, stop, protocol)
        predicted = {k: bool(np.any(v >= 1)) for k, v in levels.items()}
        u_logs = {k: t.log for k, t in unguarded.items()}
        g_logs = {k: t.log for k, t in guarded[name].items()}
        det = cfg.detector if "novelty" in plan.signals else ""
        args = (cfg, ads, plan, runs, u_logs, g_logs, predicted, near)
        table5 += prevention_tables(*args, detector=det)
        table5_collisions += prevention_tables(*args, column="collision", detector=det)
        stops = {k: guard_stops(g, float(plan.spec.vehicle.stop_speed)) for k, g in g_logs.items()}
        collisions += collision_rows(name, ads, runs, u_logs, g_logs, stops)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        survivors = survivor_rows(
            PLACEHOLDER_ADS, runs, flags, cfg.ramp.start, cfg.ramp.duration, cfg.steps
        )
    return {
        "table4": tuple(table4),
        "table5": tuple(table5),
        "table5_collisions": tuple(table5_collisions),
        "collisions": tuple(collisions),
        "ttm": tuple(ttm),
        "score_by_outcome": tuple(as_highway(r, ads) for r in outcome),
        "survival": tuple(survival),
        "survivors": tuple(as_highway(r, ads) for r in survivors),
    }
