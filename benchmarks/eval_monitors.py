"""Acceptance figures of issue 3 on testbed frames: held-out nominal FPR and anomaly flag rates.

Trains each detector on the nominal CarRacing dataset of ``deepguard.testbed`` (``runs/cache``,
written by ``deepguard collect``), holding out the last ``--holdout`` tracks; θ at FAR 0.05 is the
Gamma fit of the calibration errors (default: the detector's default ``fit(frames,
groups=tracks)``, i.e. cross-fitted out-of-fold errors over whole training tracks). Reports, per
detector, the FPR on the held-out tracks and the
fraction of held-out frames flagged under fog, rain, snow and night at full intensity (the
testbed's ``AnomalyInjector``). Target: FPR in [0.02, 0.08]; VAE and denoising ≥ 0.90 flagged.

Run: ``.venv/bin/python benchmarks/eval_monitors.py --detectors vae denoising --epochs 10``;
``--test-seeds 1000 ... 1019`` holds out freshly collected unseen tracks instead (every dataset
track then trains); ``--from-monitors CACHE/monitors/TAG`` scores the monitors a campaign trained.
Leave-tracks-out check inside the training set (to choose a method without the test tracks):
``--drop-last 2`` drops the test tracks entirely and holds out the last ``--holdout`` of the rest.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from deepguard.monitors import DETECTORS, Monitor, make_detector
from deepguard.testbed.anomalies import AnomalyConfig, AnomalyInjector, Ramp
from deepguard.testbed.data import CollectConfig, collect, load_dataset
from deepguard.testbed.errors import ArtifactMissing


def inject(frames: np.ndarray, kind: str) -> np.ndarray:
    inj = AnomalyInjector(AnomalyConfig(kind=kind, ramp=Ramp(start=0, duration=1, lo=1, hi=1)))
    return np.stack([inj(f, step=i + 1) for i, f in enumerate(frames)])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--detectors", nargs="*", default=list(DETECTORS))
    ap.add_argument("--epochs", type=int, default=10)
    ap.add_argument("--holdout", type=int, default=2, help="held-out tracks (the last ones)")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--tag", default="default")
    ap.add_argument("--val-fraction", type=float, default=0.1)
    ap.add_argument(
        "--val-split",
        default="crossfit",
        choices=("crossfit", "group_tail", "group", "tail", "blocks"),
        help="calibration frames: out-of-fold errors of whole tracks (default), the end of "
        "every track, whole tracks, the end, or spread blocks",
    )
    ap.add_argument("--cv-folds", type=int, default=2, help="folds of tracks for crossfit")
    ap.add_argument(
        "--drop-last", type=int, default=0, help="drop the last tracks entirely (inner check)"
    )
    ap.add_argument("--max-train", type=int, default=0, help="cap on training frames (0: all)")
    ap.add_argument(
        "--test-seeds",
        type=int,
        nargs="*",
        default=[],
        help="unseen tracks (>= 1000) to collect held-out nominal frames on; then every track "
        "of the dataset trains and --holdout is ignored",
    )
    ap.add_argument(
        "--from-monitors",
        default="",
        help="score saved Monitors (a campaign cache's monitors/<tag> folder, one sub-folder "
        "per detector) instead of training detectors here",
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    data = load_dataset(args.tag)
    frames, track = data["frames"], data["track"]
    if args.drop_last:
        keep = ~np.isin(track, np.unique(track)[-args.drop_last :])
        frames, track = frames[keep], track[keep]
    tracks = np.unique(track)
    if args.test_seeds:
        test_tag = "heldout-" + "-".join(map(str, args.test_seeds))
        try:
            test = load_dataset(test_tag)["frames"]
        except ArtifactMissing:
            test = collect(
                CollectConfig(seeds=tuple(args.test_seeds), tag=test_tag), progress=False
            )["frames"]
        train, train_groups = frames, track
        held_names = list(args.test_seeds)
    else:
        held = np.isin(track, tracks[-args.holdout :])
        train, test, train_groups = frames[~held], frames[held], track[~held]
        held_names = tracks[-args.holdout :].tolist()
    if args.max_train:
        train, train_groups = train[: args.max_train], train_groups[: args.max_train]
    print(
        f"train {len(train)} frames ({len(np.unique(train_groups))} tracks), "
        f"held-out {len(test)} frames (tracks {held_names})"
    )
    kinds = ("fog", "rain", "snow", "night")
    perturbed = {k: inject(test, k) for k in kinds}
    print(
        f"{'detector':<10} {'theta':>9} {'KS':>6} {'val FAR':>7} {'FPR':>6} "
        + " ".join(f"{k:>6}" for k in kinds)
        + "  train s"
    )
    for name in args.detectors:
        t0 = time.perf_counter()
        if args.from_monitors:
            (folder,) = sorted(Path(args.from_monitors).glob(f"{name}-*"))
            det = Monitor.load(folder).detector
            secs = det.training_.seconds
        else:
            det = make_detector(
                name,
                epochs=args.epochs,
                val_fraction=args.val_fraction,
                val_split=args.val_split,
                cv_folds=args.cv_folds,
                progress=False,
            ).fit(train, groups=train_groups)
            secs = time.perf_counter() - t0
        fpr = float(det.predict(test).mean())
        flags = [float(det.predict(perturbed[k]).mean()) for k in kinds]
        oof = ""
        if det.val_errors_ is not None and len(det.val_errors_) == len(train):
            # leave-tracks-out check inside the training set: each training track's
            # out-of-fold FPR at θ (its frames scored by a model that never saw it)
            per = [
                float(np.mean(det.val_errors_[train_groups == g] > det.threshold_))
                for g in np.unique(train_groups)
            ]
            oof = (
                f"  oof track FPR min/median/max {min(per):.3f}/{np.median(per):.3f}/{max(per):.3f}"
            )
        print(
            f"{name:<10} {det.threshold_:>9.6f} {det.calibration_.ks_statistic:>6.3f} "
            f"{det.calibration_.empirical_far[0]:>7.3f} {fpr:>6.3f} "
            + " ".join(f"{f:>6.3f}" for f in flags)
            + f"  {secs:7.1f}  epochs {det.training_.best_epoch}"
            + f" folds {list(det.training_.fold_best_epochs)}"
            + oof,
            flush=True,
        )


if __name__ == "__main__":
    main()
