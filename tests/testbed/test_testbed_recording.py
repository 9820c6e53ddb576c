"""Run logs: SelfOracle-style CSV fields, frames in npz."""

from __future__ import annotations

import numpy as np
import pytest

from deepguard.testbed.recording import FIELDS, RunRecorder, read_log


def test_csv_and_frames(tmp_path) -> None:
    path = tmp_path / "logs" / "run.csv"
    with RunRecorder(path, save_frames=True, model="dave2", detector="vae", track=3) as rec:
        for i in range(4):
            rec.write(
                frame=np.full((96, 96, 3), i, np.uint8),
                frameId=i,
                steering=0.5 * i,
                crashed=i == 3,
                level=i,
            )
    rows = read_log(path)
    assert len(rows) == 4 and rows[0]["model"] == "dave2" and rows[2]["steering"] == "1"
    assert rows[3]["crashed"] == "1" and rows[0]["crashed"] == "0"
    for key in (
        "frameId",
        "model",
        "detector",
        "threshold",
        "track",
        "lap",
        "loss",
        "steering",
        "throttle",
        "brake",
        "speed",
        "cte",
        "crashed",
        "level",
        "edited_steering",
    ):
        assert key in FIELDS
    with np.load(rec.frames_path) as z:
        assert z["frames"].shape == (4, 96, 96, 3)
        assert list(z["frameId"]) == [0, 1, 2, 3]


def test_unknown_field_rejected(tmp_path) -> None:
    with pytest.raises(ValueError):
        RunRecorder(tmp_path / "x.csv", colour="red")
