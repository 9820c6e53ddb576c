"""Monitor hardening (issue 20, items 6 and 7): re-signed or odd artifacts raise
``ArtifactError`` naming the file, and a degenerate Gamma fit of 20 ≤ n < 100 is refused."""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from monitor_synth import PRE, road_frames

from deepguard.monitors import ArtifactError, MCDropout, Monitor, SignalMonitor, make_detector
from deepguard.monitors.artifact import metadata_digest
from deepguard.monitors.calibration import calibrate
from deepguard.monitors.vehicle import SteeringOscillation
from deepguard.specs import CalibrationError, ResolvedBands, load_spec, shipped_spec_path

BANDS = ResolvedBands(cuts=(1.0,), zones=("N", "B1"))


def scale(frame: np.ndarray) -> np.ndarray:
    """Module-level preprocess (its name is saved)."""
    return np.moveaxis(np.asarray(frame).astype(np.float32) / 255.0, -1, 0)


def _tiny() -> torch.nn.Module:
    torch.manual_seed(0)
    return torch.nn.Sequential(
        torch.nn.Conv2d(3, 4, 3),
        torch.nn.Dropout(0.5),
        torch.nn.Flatten(),
        torch.nn.Linear(4 * 6 * 6, 1),
        torch.nn.Flatten(0),
    ).eval()


def _resign(path: Path, edit: Callable[[dict], Any]) -> None:
    """Edit a JSON artifact and recompute its ``metadata_sha256`` (a careful forger)."""
    meta = json.loads(path.read_text())
    edit(meta)
    meta["metadata_sha256"] = metadata_digest(meta)
    path.write_text(json.dumps(meta))


@pytest.fixture(scope="module")
def detector() -> Any:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        det = make_detector("sae", epochs=1, batch_size=32, val_fraction=0.2, progress=False, **PRE)
        return det.fit(road_frames(240, seed=0))


@pytest.fixture
def saved(detector: Any, tmp_path: Path) -> Path:
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        mon = Monitor.from_detector(detector, spec, filter="ar", horizon=2)
    return mon.save(tmp_path / "m")


def test_weights_that_are_a_self_symlink_are_an_artifact_error(saved: Path) -> None:
    os.remove(saved / "weights.pt")
    os.symlink("weights.pt", saved / "weights.pt")
    with pytest.raises(ArtifactError, match="symbolic-link loop") as info:
        Monitor.load(saved)
    assert str(saved / "monitor.json") in str(info.value)


@pytest.mark.parametrize(
    ("name", "why"),
    [("a\x00b", "control character"), ("a" * 300, "300 characters long"), ("a\nb", "control")],
    ids=["NUL", "300 characters", "newline"],
)
def test_a_resigned_odd_weights_file_is_an_artifact_error(saved: Path, name: str, why: str) -> None:
    _resign(saved / "monitor.json", lambda m: m.update(weights_file=name))
    with pytest.raises(ArtifactError, match=why) as info:
        Monitor.load(saved)
    assert str(saved / "monitor.json") in str(info.value)


@pytest.fixture
def uncertainty(tmp_path: Path) -> Path:
    weights = tmp_path / "ads.pt"
    torch.save(_tiny().state_dict(), weights)
    stage = MCDropout(_tiny(), scale, passes=3, weights=weights)
    return SignalMonitor(stage, BANDS).save(tmp_path / "unc")


EDITS: dict[str, tuple[Callable[[dict], Any], str]] = {
    "no weights": (lambda m: m["stage"].pop("weights"), "no 'weights' field"),
    "no passes": (lambda m: m["stage"].pop("passes"), "no 'passes' field"),
    "no sha256": (lambda m: m["stage"]["weights"][0].pop("sha256"), "no 'sha256' field"),
    "weights: []": (lambda m: m["stage"].update(weights=[]), "empty or too short"),
    "weights path of 300 characters": (
        lambda m: m["stage"]["weights"][0].update(path="/tmp/" + "a" * 300),
        "OSError",
    ),
}


@pytest.mark.parametrize("edit", EDITS, ids=list(EDITS))
def test_a_resigned_broken_signal_stage_is_an_artifact_error(uncertainty: Path, edit: str) -> None:
    change, why = EDITS[edit]
    _resign(uncertainty / "signal.json", change)
    with pytest.raises(ArtifactError, match=why) as info:
        SignalMonitor.load(uncertainty, model=_tiny(), preprocess=scale)
    assert str(uncertainty / "signal.json") in str(info.value)


def test_a_resigned_huge_window_is_an_artifact_error(tmp_path: Path) -> None:
    folder = SignalMonitor(SteeringOscillation(window=4), BANDS).save(tmp_path / "osc")
    _resign(folder / "signal.json", lambda m: m["stage"].update(window=2**70))
    with pytest.raises(ArtifactError, match="too large") as info:
        SignalMonitor.load(folder)
    assert "signal.json" in str(info.value)


def test_deeply_nested_signal_json_is_an_artifact_error(tmp_path: Path) -> None:
    (tmp_path / "signal.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ArtifactError, match="invalid signal metadata"):
        SignalMonitor.load(tmp_path)


# ---------------------------------------------------------------- item 7: small-sample fits
@pytest.mark.parametrize("n", [20, 50, 99])
def test_an_outlier_among_fewer_than_100_errors_is_refused(n: int) -> None:
    errors = np.append(np.random.default_rng(0).gamma(4.0, 0.01, size=n - 1), 1e4)
    with pytest.raises(CalibrationError, match=rf"checked at FAR 5/{n}.*outlier"):
        calibrate(errors)


@pytest.mark.parametrize("n", [20, 50, 99])
@pytest.mark.parametrize("shape", [0.5, 1.0, 4.0])
def test_honest_gamma_samples_of_fewer_than_100_errors_still_calibrate(
    n: int, shape: float
) -> None:
    rng = np.random.default_rng(n)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for _ in range(20):
            cal = calibrate(rng.gamma(shape, 0.01, size=n))
            assert cal.threshold(0.05) < 10 * cal.error_max
