"""The fast path from the command line: ``drive --guarded`` with the int8 camera monitor and the
C enforcer gives the run the reference backends give (issue 21)."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from deepguard.enforcer.native import native_available
from deepguard.monitors import Monitor, make_detector, onnx_available
from deepguard.specs import load_spec, shipped_spec_path
from deepguard.testbed import cli

pytestmark = [
    pytest.mark.skipif(not onnx_available(), reason="onnx / onnxruntime not installed"),
    pytest.mark.skipif(native_available() is not None, reason=str(native_available())),
]


def _bands(log: Path) -> list[tuple[str, str]]:
    with open(log, newline="") as handle:
        return [(row["band"], row["state"]) for row in csv.DictReader(handle)]


def test_drive_guarded_on_the_fast_backends_logs_the_reference_run(tmp_path, capsys) -> None:
    cache = str(tmp_path / "cache")
    assert cli.main(["collect", "--cache", cache, "--tracks", "1", "--steps", "80"]) == 0
    epochs = ["--epochs", "1", "--threads", "1", "--max-samples", "40"]
    assert cli.main(["train-ads", "--cache", cache, "--model", "dave2", *epochs]) == 0
    frames = np.load(next(Path(cache).rglob("*.npz")))["frames"]
    det = make_detector("sae", epochs=1, val_fraction=0.5, progress=False).fit(frames)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    Monitor.from_detector(det, spec, filter="none").save(tmp_path / "monitor")
    capsys.readouterr()
    runs = {}
    for name, backends in {
        "reference": [],
        "fast": ["--monitor-backend", "onnx-int8", "--enforcer-backend", "c"],
    }.items():
        log = tmp_path / f"{name}.csv"
        drive = ["drive", "--cache", cache, "--guarded", "--monitor", str(tmp_path / "monitor")]
        run = [*drive, "--steps", "40", "--anomaly", "fog", "--ramp-start", "0", "--log", str(log)]
        assert cli.main([*run, *backends]) == 0
        summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert summary["steps"] == 40
        runs[name] = _bands(log)
    same = np.mean([a == b for a, b in zip(runs["reference"], runs["fast"])])
    assert len(runs["fast"]) == len(runs["reference"]) and same >= 0.95
