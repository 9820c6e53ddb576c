"""Signals of ADS competence (issue 22, item 1): ``reference`` and the learned ``risk`` signal
against ``cte`` and SelfOracle, on test tracks and anomalies nobody tuned for.

DAVE-2 and the VAE are the full demo's (``demo_config()``: trained by the artifact code into
``--cache`` when missing). The runs (unguarded, 700 steps, the anomaly ramp full at step
400) are driven once into ``--runs`` and reused:

- *risk training*: tracks ``TRAIN_TRACKS``, fog/rain/snow/night at 0.75 and 1.0 and nominal;
- *test*: tracks ``TEST_TRACKS`` (used for nothing else), the same anomalies and nominal;
- *calibration*: the ADS's nominal drives on the demo's calibration tracks (500–502, 900
  steps, :func:`~deepguard.testbed.artifacts.ensure_nominal_drives`).

Each signal is FAR-calibrated on the calibration drives (θ at FAR 0.001, the shipped Gamma
rule, zero-inflated). ``risk`` is scored leave-one-anomaly-out: a run under kind k by the
model trained without any run of kind k. Per signal: the survival AUC-PRC over first
misbehaviours (:func:`~deepguard.testbed.tables.survival_rows`, ``first_onset_auc_prc``), the
lead time of the first alarm before each failing run's first misbehaviour, the fires in the
anomalous runs the ADS survived, and (new signals) the per-frame cost p50/p99.

    .venv/bin/python benchmarks/eval_competence.py --json examples/results/competence/results.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))  # bench_timing

KINDS = ("fog", "rain", "snow", "night")
INTENSITIES = (0.75, 1.0)
TRAIN_TRACKS = tuple(range(600, 610))
TEST_TRACKS = (2000, 2001, 2002, 2003)
FAR = 0.001


def run_specs(tracks: tuple[int, ...]) -> list[Any]:
    """Every anomaly setting and the nominal run on each of ``tracks``."""
    from deepguard.testbed.risk_training import RunSpec

    out = [RunSpec(track=t) for t in tracks]
    out += [
        RunSpec(track=t, kind=k, intensity=i) for k in KINDS for i in INTENSITIES for t in tracks
    ]
    return out


def ads_and_config(cache: Path) -> tuple[Any, Any]:
    """The full demo's DAVE-2 (trained into ``cache`` when missing) and its config."""
    import torch

    from deepguard.testbed.artifacts import ensure_ads, ensure_dataset, load_ads
    from deepguard.testbed.config import demo_config
    from deepguard.testbed.errors import ArtifactMissing

    torch.set_num_threads(1)
    cfg = demo_config()
    try:
        return load_ads("dave2", cfg, cache), cfg
    except ArtifactMissing:
        return ensure_ads("dave2", ensure_dataset(cfg, cache, False), cfg, cache, False), cfg


def drive_phase(part: str, cache: Path, runs: Path) -> dict[str, Any]:
    """Drive (or read back) the ``part`` runs: ``train`` or ``test``."""
    from deepguard.testbed.risk_training import drive_runs

    driver, _ = ads_and_config(cache)
    tracks = TRAIN_TRACKS if part == "train" else TEST_TRACKS
    return drive_runs(
        driver,
        run_specs(tracks),
        runs / part,
        save_frames=part == "test",
        progress=lambda key: print(f"{part}: {key}", flush=True),
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("runs/cache"))
    parser.add_argument("--runs", type=Path, default=Path("runs/competence"))
    parser.add_argument("--drive-only", choices=("train", "test"), help="only drive these runs")
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    if args.drive_only:
        drive_phase(args.drive_only, args.cache, args.runs)
        print(f"{args.drive_only} runs ready in {time.perf_counter() - t0:.0f} s")
        return 0
    results = evaluate(args.cache, args.runs)
    results["meta"]["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(results, indent=2)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text)
    return 0


def labelled(logs: dict[str, Any]) -> dict[str, Any]:
    """Run key → (anomaly kind or None, log): what :func:`train_risk_models` takes."""
    from deepguard.testbed.risk_training import kind_of_key

    return {key: (kind_of_key(key), log) for key, log in logs.items()}


def stage_scores(stage: Any, inputs: list[Any]) -> Any:
    """A stage's per-step scores along one run (fresh state, NaN where it faulted)."""
    from deepguard.monitors.signals import SignalMonitor

    return SignalMonitor(stage).score_batch(inputs).scores


def threshold_at(nominal: list[Any], far: float) -> float:
    """θ(``far``) of a signal from its nominal per-run scores: the shipped zero-inflated Gamma
    rule (``calibrate_signal``), as the testbed calibrates every signal."""
    import numpy as np

    from deepguard.monitors.signal_calibration import calibrate_signal

    scores = np.concatenate([s[np.isfinite(s)] for s in nominal])
    return float(calibrate_signal(scores, [far]).threshold(far))


def alarm_stats(scores: dict[str, Any], flags: dict[str, Any], theta: float) -> dict[str, Any]:
    """At θ: per failing run, the lead of the first alarm within the 250 steps (5 s) before its
    first misbehaviour (steps); the anomalous runs survived and how many of them alarmed."""
    import numpy as np

    leads, missed, fired, survived = [], 0, 0, 0
    for key, s in scores.items():
        if key.startswith("nominal"):
            continue
        onsets = np.flatnonzero(flags[key])
        alarms = np.flatnonzero(np.nan_to_num(s, nan=np.inf) >= theta)
        if not len(onsets):
            survived += 1
            fired += int(len(alarms) > 0)
            continue
        first = int(onsets[0])
        before = alarms[(alarms < first) & (alarms >= first - 250)]
        if len(before):
            leads.append(first - int(before[0]))
        else:
            missed += 1
    return {
        "failing_runs": len(leads) + missed,
        "alarmed_before_first": len(leads),
        "lead_steps_median": float(np.median(leads)) if leads else None,
        "lead_steps": sorted(leads),
        "survivors": survived,
        "survivors_fired": fired,
    }


def survival(name: str, scores: dict[str, Any], flags: dict[str, Any], theta: float) -> Any:
    """The survival rows (``testbed.tables.survival_rows``) of one signal's scores."""
    from deepguard.testbed.config import AnomalySetting
    from deepguard.testbed.metrics import WindowProtocol
    from deepguard.testbed.runs import RecordedRun
    from deepguard.testbed.tables import ScoredRuns, survival_rows

    runs = []
    for key in scores:
        head, track = key.split("/")[0], int(key.split("/track")[1].split("/")[0])
        setting = None
        if head != "nominal":
            kind, level = head.split("@")
            setting = AnomalySetting(kind=kind, intensity=float(level))
        runs.append(RecordedRun(setting, track, key))
    scored = ScoredRuns(runs, scores, flags)
    return survival_rows(name, "dave2", "", scored, theta, WindowProtocol())


def unbanded(stage: Any) -> Any:
    """A monitor of ``stage`` whose one cut no score reaches: every step is scored and banded."""
    import numpy as np

    from deepguard.monitors.signals import SignalMonitor

    monitor = SignalMonitor(stage)
    monitor.fit_bands(np.zeros(10), cuts={"B1": 1e6})
    return monitor


def timing(step: Any, inputs: list[Any], passes: int = 3) -> dict[str, float]:
    """p50/p99 (µs) of ``step(x)`` over ``inputs``, ``passes`` times, the clock's overhead
    subtracted (``bench_timing``, as ``deepguard bench`` times)."""
    from bench_timing import clock_overhead_ns, latency_stats

    clock = time.perf_counter_ns
    samples = []
    for _ in range(passes):
        for x in inputs:
            t0 = clock()
            step(x)
            samples.append(clock() - t0)
    return latency_stats(samples, clock_overhead_ns())


def novelty_scores(cache: Path, cfg: Any, frames: dict[str, Any]) -> dict[str, Any]:
    """SelfOracle's score per run: the VAE's raw errors, window maximum
    (``cfg.selforacle_window`` frames), as the campaign computes it."""
    from deepguard.monitors import WindowMax, filter_series
    from deepguard.testbed.artifacts import ensure_dataset, ensure_monitor

    monitor = ensure_monitor("vae", ensure_dataset(cfg, cache, False), cfg, cache, False)
    window = WindowMax(cfg.selforacle_window)
    return {k: filter_series(window, monitor.errors(f)) for k, f in frames.items()}


def frames_of(folder: Path, keys: list[str]) -> dict[str, Any]:
    import numpy as np

    out = {}
    for key in keys:
        with np.load(folder / key / "run.frames.npz") as z:
            out[key] = z["frames"]
    return out


def evaluate(cache: Path, runs: Path) -> dict[str, Any]:
    """Every measurement (module doc)."""
    import numpy as np

    from deepguard.monitors.reference import ReferenceDisagreement
    from deepguard.monitors.risk import RiskSignal
    from deepguard.monitors.risk_model import RiskTrainingConfig
    from deepguard.monitors.vehicle import CrossTrackError
    from deepguard.testbed.artifacts import ensure_nominal_drives
    from deepguard.testbed.guards import readings_of
    from deepguard.testbed.reference_readings import map_reading, map_readings_of
    from deepguard.testbed.risk_training import kind_of_key, misbehaviour_flags, train_risk_models

    t0 = time.perf_counter()
    driver, cfg = ads_and_config(cache)
    cal_logs, cal_frames = ensure_nominal_drives("dave2", driver, cfg, cache, False)
    train_logs = drive_phase("train", cache, runs)
    test_logs = drive_phase("test", cache, runs)
    t_drive = time.perf_counter() - t0

    config = RiskTrainingConfig()
    t1 = time.perf_counter()
    models = train_risk_models(config, labelled(train_logs), KINDS, folder=runs / "risk-models")
    t_train = time.perf_counter() - t1

    # per signal: nominal calibration scores (one array per drive) and test scores by key
    test_map = {k: map_readings_of(log) for k, log in test_logs.items()}
    cal_map = [map_readings_of(log) for log in cal_logs]
    flags = {k: misbehaviour_flags(log) for k, log in test_logs.items()}
    signals: dict[str, dict[str, Any]] = {}  # signal -> held-out kind ("" all) -> scores
    cal: dict[str, dict[str, list[Any]]] = {}
    signals["cte"] = {
        "": {k: stage_scores(CrossTrackError(), readings_of(v)) for k, v in test_logs.items()}
    }
    cal["cte"] = {"": [stage_scores(CrossTrackError(), readings_of(v)) for v in cal_logs]}
    signals["reference"] = {
        "": {k: stage_scores(ReferenceDisagreement(), v) for k, v in test_map.items()}
    }
    cal["reference"] = {"": [stage_scores(ReferenceDisagreement(), v) for v in cal_map]}
    signals["risk"], cal["risk"] = {}, {}
    for kind, model in models.items():
        signals["risk"][kind] = {
            k: stage_scores(RiskSignal(model), v)
            for k, v in test_map.items()
            if kind_of_key(k) in (kind, None)
        }
        cal["risk"][kind] = [stage_scores(RiskSignal(model), v) for v in cal_map]
    test_frames = frames_of(runs / "test", list(test_logs))
    signals["SelfOracle"] = {"": novelty_scores(cache, cfg, test_frames)}
    cal["SelfOracle"] = {"": list(novelty_scores(cache, cfg, dict(enumerate(cal_frames))).values())}
    del test_frames

    out: dict[str, Any] = {"signals": {}}
    for name, by_kind in signals.items():
        per_kind, pooled_scores, pooled_flags, thetas = {}, {}, {}, {}
        for kind in KINDS:
            source = by_kind.get(kind, by_kind.get(""))
            theta = threshold_at(cal[name].get(kind, cal[name].get("")), FAR)
            thetas[kind] = theta
            mine = {k: v for k, v in source.items() if kind_of_key(k) in (kind, None)}
            row = survival(name, mine, flags, theta)[0]
            per_kind[kind] = {
                "first_onset_auc_prc": row.first_onset_auc_prc,
                "auc_prc": row.auc_prc,
                "theta": theta,
                **alarm_stats(mine, flags, theta),
            }
            for k, v in mine.items():  # nominal runs once per held-out kind, for every signal
                key = f"{k}/{kind}" if kind_of_key(k) is None else k
                pooled_scores[key], pooled_flags[key] = v, flags[k]
        pooled = survival(name, pooled_scores, pooled_flags, float(np.mean(list(thetas.values()))))
        alarms = [per_kind[k] for k in KINDS]
        leads = sorted(x for a in alarms for x in a["lead_steps"])
        out["signals"][name] = {
            "first_onset_auc_prc": pooled[0].first_onset_auc_prc,
            "first_onset_auc_prc_per_kind_mean": float(
                np.mean([a["first_onset_auc_prc"] for a in alarms])
            ),
            "auc_prc": pooled[0].auc_prc,
            "failing_runs": sum(a["failing_runs"] for a in alarms),
            "alarmed_before_first": sum(a["alarmed_before_first"] for a in alarms),
            "lead_steps_median": float(np.median(leads)) if leads else None,
            "survivors": sum(a["survivors"] for a in alarms),
            "survivors_fired": sum(a["survivors_fired"] for a in alarms),
            "per_kind": per_kind,
        }

    sample = [r for k in sorted(test_map)[:4] for r in test_map[k]]
    reference_mon = unbanded(ReferenceDisagreement())
    risk_mon = unbanded(RiskSignal(models[KINDS[0]]))
    from deepguard.testbed.sim import CarRacingSim

    sim = CarRacingSim(seed=TEST_TRACKS[0])
    sim.reset()
    state = sim.state()
    out["cost_us"] = {
        "reference": timing(reference_mon.step, sample),
        "risk": timing(risk_mon.step, sample),
        "map_reading": timing(lambda _: map_reading(sim.track, state, 0.0), sample[:2000], 1),
        "cte (comparison)": timing(unbanded(CrossTrackError()).step, sample),
    }
    sim.close()
    so, risk = out["signals"]["SelfOracle"], out["signals"]["risk"]
    margin = risk["first_onset_auc_prc"] - so["first_onset_auc_prc"]
    mean_margin = (
        risk["first_onset_auc_prc_per_kind_mean"] - so["first_onset_auc_prc_per_kind_mean"]
    )
    out["target"] = {
        "rule": "risk first_onset_auc_prc >= SelfOracle's + 0.10",
        "risk": risk["first_onset_auc_prc"],
        "SelfOracle": so["first_onset_auc_prc"],
        "margin": margin,
        "met": bool(margin >= 0.10),
        "per_kind_mean_margin": mean_margin,
        "met_per_kind_mean": bool(mean_margin >= 0.10),
    }
    out["risk_models"] = {
        k: m.meta.trained_on | {"weights_sha256": m.meta.weights_sha256} for k, m in models.items()
    }
    out["meta"] = {
        "far": FAR,
        "train_tracks": TRAIN_TRACKS,
        "test_tracks": TEST_TRACKS,
        "calibration_tracks": cfg.calibration_tracks,
        "kinds": KINDS,
        "intensities": INTENSITIES,
        "risk_training": config.model_dump(),
        "drive_seconds": round(t_drive, 1),
        "train_seconds": round(t_train, 1),
    }
    return out


if __name__ == "__main__":
    raise SystemExit(main())
