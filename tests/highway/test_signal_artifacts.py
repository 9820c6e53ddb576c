"""Saved highway signal monitors load like the library's: their stage kinds are registered
with :func:`deepguard.monitors.signals.register_stage_kind`."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from deepguard.monitors.artifact import metadata_digest
from deepguard.monitors.errors import ArtifactError
from deepguard.monitors.signals import SignalMonitor
from deepguard.testbed.highway.signals import TimeHeadway, TimeToCollision


@pytest.mark.parametrize("stage", [TimeToCollision(floor=0.1), TimeHeadway()])
def test_a_saved_highway_monitor_loads_with_its_bands(stage, tmp_path: Path) -> None:
    monitor = SignalMonitor(stage, name=stage.kind)
    monitor.fit_bands(np.linspace(0.01, 0.3, 200), cuts={"B1": 0.4, "B2": 0.6})
    monitor.save(tmp_path)
    loaded = SignalMonitor.load(tmp_path)
    assert type(loaded.stage) is type(stage) and loaded.stage.config() == stage.config()
    assert loaded.bands == monitor.bands


def test_an_unknown_stage_kind_is_a_clear_artifact_error(tmp_path: Path) -> None:
    monitor = SignalMonitor(TimeToCollision(), name="ttc")
    monitor.fit_bands(np.linspace(0.01, 0.3, 200), cuts={"B1": 0.4})
    monitor.save(tmp_path)
    meta = json.loads((tmp_path / "signal.json").read_text())
    meta["kind"] = "warp_drive"
    meta["metadata_sha256"] = metadata_digest(meta)  # a well-formed file of an unknown kind
    (tmp_path / "signal.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="unknown stage kind 'warp_drive'.*register_stage_kind"):
        SignalMonitor.load(tmp_path)
