"""Do the camera-monitor backends give the float32 monitor's verdicts on a campaign's drives?

For each detector monitor a campaign trained (read from its ``--cache``), every frame the
campaign recorded on its unguarded test drives (nominal and anomalous, ``<out>/cells``) is
scored by every backend, and the band (the verdict the enforcer reads) compared with the torch
float32 reference's, frame by frame; with ``--compare OUT_B``, Table 4 of the campaign run
on another backend (``deepguard demo --quick --monitor-backend onnx-int8 --out OUT_B``) is
compared row by row with the reference run's.

    python benchmarks/eval_backends.py --out runs/demo-quick --cache .cache \\
        --compare runs/demo-quick-int8 [--json FILE]

Target (issue 21): ≥ 99.9 % of frames banded as float32 bands them, Table 4 within ±0.01
TPR / FPR.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any


def recorded_runs(out: Path) -> dict[str, Path]:
    """Cell key → frames file of every unguarded run the campaign at ``out`` recorded."""
    cells = out / "cells"
    return {
        str(path.parent.relative_to(cells)): path
        for path in sorted(cells.glob("unguarded/**/run.frames.npz"))
    }


def agreement(out: Path, cache: Path) -> dict[str, Any]:
    """Per detector and backend: frames, frames banded as float32, their share, the largest
    relative error difference, split into nominal and anomalous drives."""
    import numpy as np

    from deepguard.monitors import BACKENDS, onnx_available
    from deepguard.testbed.artifacts import load_monitor
    from deepguard.testbed.config import CampaignConfig

    cfg = CampaignConfig.model_validate_json((out / "campaign.json").read_text())
    runs = recorded_runs(out)
    if not runs:
        raise SystemExit(f"no recorded unguarded runs under {out / 'cells'}")
    backends = BACKENDS if onnx_available() else ("torch",)
    rows: dict[str, Any] = {}
    for detector in cfg.detectors:
        reference = load_monitor(
            detector, cfg.model_copy(update={"monitor_backend": "torch"}), cache
        )
        for backend in backends[1:]:
            monitor = load_monitor(
                detector, cfg.model_copy(update={"monitor_backend": backend}), cache
            )
            counts: dict[str, list[int]] = {"nominal": [0, 0], "anomalous": [0, 0]}
            worst = 0.0
            for key, path in runs.items():
                with np.load(path) as z:
                    frames = z["frames"]
                want, got = reference.score_batch(frames), monitor.score_batch(frames)
                kind = "nominal" if "/nominal/" in f"/{key}/" else "anomalous"
                counts[kind][0] += len(frames)
                counts[kind][1] += int(np.sum(want.bands == got.bands))
                worst = max(worst, float(np.max(np.abs(got.errors / want.errors - 1))))
            total = [sum(c[0] for c in counts.values()), sum(c[1] for c in counts.values())]
            rows[f"{detector}/{backend}"] = {
                **{
                    kind: {"frames": n, "same_band": same, "pct": round(100 * same / max(n, 1), 3)}
                    for kind, (n, same) in counts.items()
                },
                "all": {
                    "frames": total[0],
                    "same_band": total[1],
                    "pct": round(100 * total[1] / max(total[0], 1), 3),
                },
                "max_relative_error_difference": worst,
            }
    return rows


def table4_differences(reference: Path, other: Path) -> list[dict[str, Any]]:
    """Table 4 rows of two campaign runs side by side, with their TPR / FPR differences."""
    from deepguard.testbed.results import CampaignResults

    a, b = (
        CampaignResults.read(reference / "results.json"),
        CampaignResults.read(other / "results.json"),
    )
    index = {(r.approach, r.ads, r.detector): r for r in b.table4}
    rows = []
    for row in a.table4:
        twin = index.get((row.approach, row.ads, row.detector))
        if twin is None:
            continue
        rows.append(
            {
                "approach": row.approach,
                "ads": row.ads,
                "detector": row.detector,
                "auc_prc": (row.auc_prc, twin.auc_prc),
                "tpr": (row.tpr, twin.tpr),
                "fpr": (row.fpr, twin.fpr),
                "d_tpr": None if row.tpr is None or twin.tpr is None else twin.tpr - row.tpr,
                "d_fpr": None if row.fpr is None or twin.fpr is None else twin.fpr - row.fpr,
            }
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", required=True, type=Path, help="the reference campaign's output")
    p.add_argument("--cache", required=True, type=Path, help="its artifact cache")
    p.add_argument("--compare", type=Path, help="the same campaign run on another backend")
    p.add_argument("--json", type=Path, help="also write the figures as JSON")
    args = p.parse_args(argv)
    results: dict[str, Any] = {"agreement": agreement(args.out, args.cache)}
    if args.compare:
        results["table4"] = table4_differences(args.out, args.compare)
    for name, row in results["agreement"].items():
        print(
            f"{name}: {row['all']['pct']} % of {row['all']['frames']} frames banded as float32 "
            f"(nominal {row['nominal']['pct']} %, anomalous {row['anomalous']['pct']} %); "
            f"largest relative error difference {row['max_relative_error_difference']:.2e}"
        )
    for row in results.get("table4", []):
        print(
            f"Table 4 {row['approach']}/{row['ads']}/{row['detector']}: "
            f"TPR {row['tpr'][0]} -> {row['tpr'][1]}, FPR {row['fpr'][0]} -> {row['fpr'][1]}, "
            f"AUC-PRC {row['auc_prc'][0]} -> {row['auc_prc'][1]}"
        )
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
