"""Saved monitors: weights and metadata are integrity-checked, the weights stay in the folder."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from monitor_synth import road_frames

from deepguard.monitors import DETECTORS, ArtifactError, Monitor
from deepguard.monitors.artifact import metadata_digest
from deepguard.specs import load_spec, shipped_spec_path

CALIBRATED = load_spec(shipped_spec_path("deepguard-calibrated"))


@pytest.fixture
def saved(trained: dict, tmp_path: Path) -> Path:
    return Monitor.from_detector(trained["sae"], CALIBRATED, filter="ar", horizon=2).save(
        tmp_path / "m"
    )


def _meta(folder: Path) -> dict:
    return json.loads((folder / "monitor.json").read_text())


def _write(folder: Path, meta: dict, *, resign: bool) -> None:
    """Write edited metadata; ``resign`` recomputes the metadata hash (a careful forger)."""
    if resign:
        meta["metadata_sha256"] = metadata_digest(meta)
    (folder / "monitor.json").write_text(json.dumps(meta, indent=2))


@pytest.mark.parametrize("name", DETECTORS)
def test_load_builds_the_registered_class_with_identical_scores(
    trained: dict, tmp_path: Path, name: str
) -> None:
    mon = Monitor.from_detector(trained[name], CALIBRATED, filter="ar", horizon=2)
    loaded = Monitor.load(mon.save(tmp_path / name))
    assert type(loaded.detector) is type(mon.detector) and loaded.detector.name == name
    frames = road_frames(12, seed=9)
    np.testing.assert_array_equal(loaded.score_batch(frames).scores, mon.score_batch(frames).scores)


EDITS = {
    "cut point raised to 1e9 (the guard would never fire)": lambda m: m["bands"].update(
        cuts=[1e9] * len(m["bands"]["cuts"])
    ),
    "filter coefficient": lambda m: m["filter"]["coefs"].__setitem__(0, 0.0),
    "calibration shape": lambda m: m["calibration"].update(shape=m["calibration"]["shape"] * 2),
    "detector far": lambda m: m["detector"]["config"].update(far=0.5),
    "new key": lambda m: m.update(note="hello"),
}


@pytest.mark.parametrize("edit", EDITS, ids=list(EDITS))
def test_edited_metadata_is_refused_naming_the_file(saved: Path, edit: str) -> None:
    meta = _meta(saved)
    EDITS[edit](meta)
    _write(saved, meta, resign=False)
    with pytest.raises(ArtifactError, match=r"monitor\.json.*sha256.*edited") as info:
        Monitor.load(saved)
    assert str(saved / "monitor.json") in str(info.value)


def test_unhashed_or_old_format_metadata_is_refused(saved: Path) -> None:
    meta = _meta(saved)
    del meta["metadata_sha256"]
    meta["format_version"] = 1
    _write(saved, meta, resign=False)
    with pytest.raises(ArtifactError, match="no metadata_sha256.*version 1"):
        Monitor.load(saved)


def test_resigned_but_inconsistent_metadata_is_still_refused(saved: Path) -> None:
    """Past the hash, the weights must fit the declared net and the schema must hold."""
    meta = _meta(saved)
    meta["detector"]["config"]["hidden"] = [64]  # weights no longer fit the declared net
    _write(saved, meta, resign=True)
    with pytest.raises(ArtifactError, match="does not fit"):
        Monitor.load(saved)
    meta["unexpected"] = True
    _write(saved, meta, resign=True)
    with pytest.raises(ArtifactError, match="invalid"):
        Monitor.load(saved)
    (saved / "monitor.json").write_text("{not json")
    with pytest.raises(ArtifactError, match="invalid"):
        Monitor.load(saved)


def test_corrupted_weights_are_refused(saved: Path, tmp_path: Path) -> None:
    weights = saved / "weights.pt"
    raw = bytearray(weights.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    weights.write_bytes(bytes(raw))
    with pytest.raises(ArtifactError, match="sha256"):
        Monitor.load(saved)
    with pytest.raises(ArtifactError, match="no monitor.json"):
        Monitor.load(tmp_path / "missing")


@pytest.mark.parametrize(
    "weights_file", ["/etc/passwd", "../weights.pt", "sub/../../weights.pt", "C:\\w.pt", ""]
)
def test_weights_file_outside_the_folder_is_refused(saved: Path, weights_file: str) -> None:
    meta = _meta(saved)
    meta["weights_file"] = weights_file
    _write(saved, meta, resign=True)
    with pytest.raises(ArtifactError, match="weights_file"):
        Monitor.load(saved)


def test_weights_symlinked_out_of_the_folder_are_refused(saved: Path, tmp_path: Path) -> None:
    outside = tmp_path / "elsewhere.pt"
    os.replace(saved / "weights.pt", outside)
    (saved / "weights.pt").symlink_to(outside)  # same bytes, same sha256, but outside
    with pytest.raises(ArtifactError, match="leads out of"):
        Monitor.load(saved)


def test_save_writes_both_hashes_and_loads_back(saved: Path) -> None:
    meta = _meta(saved)
    assert len(meta["weights_sha256"]) == 64 and meta["metadata_sha256"] == metadata_digest(meta)
    assert meta["format_version"] == 2 and meta["weights_file"] == "weights.pt"
    assert Monitor.load(saved).bands.cuts == tuple(meta["bands"]["cuts"])
