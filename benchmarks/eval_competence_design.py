"""The design choices of the competence signals, made on the risk-training runs only (tracks
600–609 of ``eval_competence.py``; no test track, no calibration drive): the ``reference``
window and the risk model's width and weight decay, each scored by the survival AUC-PRC over
first misbehaviours, pooled over the four held-out kinds as ``eval_competence.py`` pools
them, and per kind. A risk model for kind k is trained on the training runs of the other
kinds (leave-one-anomaly-out) and scored on the training runs of kind k.

    .venv/bin/python benchmarks/eval_competence_design.py \
        --json examples/results/competence/design.json
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import eval_competence as ec  # noqa: E402

REFERENCE_WINDOWS = (1, 5, 10)
RISK_CONFIGS = {
    "hidden 32, weight decay 1e-4, 40 epochs": {"hidden": 32, "weight_decay": 1e-4, "epochs": 40},
    "hidden 16, weight decay 1e-2, 20 epochs": {"hidden": 16, "weight_decay": 1e-2, "epochs": 20},
    "hidden 8, weight decay 1e-2, 20 epochs (chosen)": {},
    "hidden 8, weight decay 3e-2, 20 epochs": {"weight_decay": 3e-2},
    "logistic regression, 20 epochs": {"hidden": 0},
}


def design(cache: Path, runs: Path) -> dict[str, Any]:
    """Every design comparison (module doc)."""
    import numpy as np

    from deepguard.monitors.reference import ReferenceDisagreement
    from deepguard.monitors.risk import RiskFeatures, features_of
    from deepguard.monitors.risk_model import RiskTrainingConfig, train_risk_model
    from deepguard.monitors.vehicle import CrossTrackError
    from deepguard.testbed.guards import readings_of
    from deepguard.testbed.reference_readings import map_readings_of
    from deepguard.testbed.risk_training import (
        kind_of_key,
        loao_keys,
        misbehaviour_flags,
        risk_labels,
    )

    logs = ec.drive_phase("train", cache, runs)
    flags = {k: misbehaviour_flags(log) for k, log in logs.items()}
    maps = {k: map_readings_of(log) for k, log in logs.items()}
    labelled = ec.labelled(logs)

    def measure(score: Any) -> dict[str, Any]:
        pooled, pooled_flags, per_kind = {}, {}, {}
        for kind in ec.KINDS:
            mine = {k: score(kind, k) for k in logs if kind_of_key(k) in (kind, None)}
            row = ec.survival("design", mine, flags, 1.0)[0]
            per_kind[kind] = row.first_onset_auc_prc
            for k, v in mine.items():
                key = f"{k}/{kind}" if kind_of_key(k) is None else k
                pooled[key], pooled_flags[key] = v, flags[k]
        row = ec.survival("design", pooled, pooled_flags, 1.0)[0]
        return {"first_onset_auc_prc": row.first_onset_auc_prc, "per_kind": per_kind}

    out: dict[str, Any] = {
        "runs": len(logs),
        "failing": {
            kind: int(sum(flags[k].any() for k in logs if kind_of_key(k) == kind))
            for kind in ec.KINDS
        },
    }
    cte = {k: ec.stage_scores(CrossTrackError(), readings_of(log)) for k, log in logs.items()}
    out["cte"] = measure(lambda _, k: cte[k])
    out["reference"] = {}
    for window in REFERENCE_WINDOWS:
        ref = {k: ec.stage_scores(ReferenceDisagreement(window=window), m) for k, m in maps.items()}
        out["reference"][f"window {window}"] = measure(lambda _, k, ref=ref: ref[k])
    base = RiskTrainingConfig()
    feats = {k: np.nan_to_num(features_of(m, base.windows)) for k, m in maps.items()}
    names = RiskFeatures(base.windows).names
    out["risk"], chosen = {}, {}
    for label, update in RISK_CONFIGS.items():
        config = base.model_copy(update=update)
        models = {}
        for kind in ec.KINDS:
            keys = loao_keys(labelled, kind)
            x = np.concatenate([feats[k] for k in keys])
            y = np.concatenate([risk_labels(flags[k], config.horizon) for k in keys])
            models[kind] = train_risk_model(x, y, config, feature_names=names)
        out["risk"][label] = measure(lambda kind, k, m=models: m[kind].predict(feats[k]))
        if not update:  # the chosen model: where its false alarms are, and in sample
            chosen = models
    everything = list(logs)
    x = np.concatenate([feats[k] for k in everything])
    y = np.concatenate([risk_labels(flags[k], base.horizon) for k in everything])
    in_sample = train_risk_model(x, y, base, feature_names=names)
    out["risk in sample (trained on every kind)"] = measure(
        lambda _, k: in_sample.predict(feats[k])
    )
    ref = {k: ec.stage_scores(ReferenceDisagreement(), m) for k, m in maps.items()}
    out["false alarms"] = {
        "risk (chosen)": window_maxima(lambda kind, k: chosen[kind].predict(feats[k]), flags),
        "reference": window_maxima(lambda _, k: ref[k], flags),
    }
    return out


def window_maxima(score: Any, flags: dict[str, Any]) -> dict[str, Any]:
    """Where the negatives that outrank a typical positive are: the 2 s windows (survival
    protocol) of the nominal runs and of the survivors whose maximum reaches the median
    maximum of the windows before the first misbehaviours."""
    import numpy as np

    from deepguard.testbed.metrics import RunTrace, WindowProtocol, anomaly_windows, normal_windows
    from deepguard.testbed.risk_training import kind_of_key

    protocol = WindowProtocol()
    positives, nominal, survivors = [], [], []
    for kind in ec.KINDS:
        for key, f in flags.items():
            if kind_of_key(key) not in (kind, None):
                continue
            s = np.asarray(score(kind, key))
            if kind_of_key(key) is not None and f.any():
                first = int(np.flatnonzero(f)[0])
                trace = RunTrace(s[: first + 1], np.arange(first + 1) == first)
                positives += [s[w.start : w.end].max() for w in anomaly_windows([trace], protocol)]
                continue
            maxima = [s[w.start : w.end].max() for w in normal_windows([RunTrace(s, f)], protocol)]
            (nominal if kind_of_key(key) is None else survivors).extend(maxima)
    median = float(np.median(positives))
    return {
        "positive_windows": len(positives),
        "median_positive_max": median,
        "nominal_windows": len(nominal),
        "nominal_at_or_above": int(np.sum(np.array(nominal) >= median)),
        "survivor_windows": len(survivors),
        "survivor_at_or_above": int(np.sum(np.array(survivors) >= median)),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("runs/cache"))
    parser.add_argument("--runs", type=Path, default=Path("runs/competence"))
    parser.add_argument("--json", type=Path, help="write the results here")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    results = design(args.cache, args.runs)
    results["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(results, indent=2)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
