"""Cross-fitted calibration (``val_split="crossfit"``, the default with groups)."""

from __future__ import annotations

import numpy as np
import pytest
from monitor_synth import PRE, fog, road_frames

from deepguard.monitors import make_detector


@pytest.fixture(scope="module")
def tracks() -> tuple[np.ndarray, np.ndarray]:
    """Four "tracks" of 50 frames in recording order; the third one is foggy (unlike the rest).

    Dealt round-robin into two folds ({4, 2} and {9, 7}), each fold model trains on half.
    """
    parts = [road_frames(50, seed=s) for s in range(4)]
    parts[2] = fog(parts[2], 0.5)
    return np.concatenate(parts), np.repeat([4, 9, 2, 7], 50)


def _fit(frames: np.ndarray, groups: np.ndarray | None, **options: object):
    opts = {"epochs": 4, "batch_size": 32, "progress": False, **PRE, **options}
    return make_detector("sae", **opts).fit(frames, groups=groups)


def test_crossfit_is_the_default_and_calibrates_on_every_frame(tracks) -> None:
    frames, groups = tracks
    det = _fit(frames, groups)
    t = det.training_
    assert det.config.val_split == "crossfit"
    assert t.cv_folds == det.config.cv_folds == len(t.fold_best_epochs)
    # fold models get the final model's step budget: epochs · n / n_fold passes (each fold model
    # trains on 100 of the 200 frames: twice the passes); the final model the mean in full passes
    assert all(1 <= e <= 2 * det.config.epochs for e in t.fold_best_epochs)
    # every frame of every track contributes one out-of-fold error to the Gamma fit
    assert det.val_errors_.shape == (len(frames),) and det.calibration_.n == len(frames)
    assert np.all(det.val_errors_ > 0)
    assert t.n_train == len(frames)  # the returned model is trained on all frames
    assert t.epochs_run == t.best_epoch == max(1, round(np.mean(t.fold_best_epochs) / 2))
    assert det.threshold_ == pytest.approx(det.calibration_.threshold(0.05))


def test_out_of_fold_errors_come_from_models_that_never_saw_the_track(tracks) -> None:
    """The foggy track is novel to its fold's model but not to the final model."""
    frames, groups = tracks
    det = _fit(frames, groups, epochs=6)
    foggy = groups == 2
    in_sample = det.decision_function(frames[foggy])
    assert det.val_errors_[foggy].mean() > in_sample.mean()
    assert det.val_errors_[foggy].mean() > det.val_errors_[~foggy].mean()


def test_crossfit_is_deterministic_and_folds_capped_by_groups(tracks) -> None:
    frames, groups = tracks
    a = _fit(frames, groups, cv_folds=3, seed=2)
    b = _fit(frames, groups, cv_folds=3, seed=2)
    np.testing.assert_array_equal(a.val_errors_, b.val_errors_)
    np.testing.assert_array_equal(
        a.decision_function(frames[:20]), b.decision_function(frames[:20])
    )
    c = _fit(frames[:80], groups[:80], cv_folds=5)  # two groups: two folds
    assert c.training_.cv_folds == 2


def test_crossfit_without_groups_or_with_one_group_holds_out_the_tail(tracks) -> None:
    frames, groups = tracks
    for g in (None, np.zeros(len(frames), dtype=int)):
        det = _fit(frames, g, val_fraction=0.2)
        t = det.training_
        assert t.cv_folds == 0 and t.n_val == 40 and t.n_train + t.n_val == len(frames)
        assert det.calibration_.n == 40
