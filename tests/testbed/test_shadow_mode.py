"""Shadow mode: while the human drives, the ADS keeps computing its command, and the guard's
vehicle signals read *that* command, so that a signal of the ADS's competence (``reference``)
can say when the ADS may resume (specs/deepguard-resume.yaml)."""

from __future__ import annotations

import csv
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from deepguard.enforcer import Enforcer, Guard, OnReading, compile_spec
from deepguard.specs import ResolvedBands, load_spec, shipped_spec_path
from deepguard.testbed.loop import DriveConfig, drive

ADS_STEER = 0.7  # the ADS steers hard left, always: it drifts off and is stopped


class SteersLeft:
    name = "steers-left"

    def reset(self) -> None: ...

    def act(self, frame: np.ndarray, speed: float) -> np.ndarray:
        return np.array([ADS_STEER, 0.4, 0.0])


class Fog:
    def reset(self) -> None: ...

    def step(self, frame: Any) -> str:
        return "B2"


class Drift:
    def reset(self) -> None: ...

    def step(self, reading: Any) -> float:
        return abs(float(reading.cte))


class SeenSteering:
    """A stand-in ``reference`` stage: records the steering of every reading, scores 0."""

    def __init__(self) -> None:
        self.seen: list[float] = []

    def reset(self) -> None:
        self.seen.clear()

    def step(self, reading: Any) -> float:
        self.seen.append(float(reading.steering))
        return 0.0


def test_the_guard_reads_the_ads_command_while_the_human_drives() -> None:
    automaton = compile_spec(load_spec(shipped_spec_path("deepguard-resume")))
    bands = {
        "cte": ResolvedBands(cuts=(1.0, 1.6, 2.0), zones=("N", "B1", "B2", "B3")),
        "reference": ResolvedBands(cuts=(0.5,), zones=("N", "B1")),
    }
    seen = SeenSteering()
    signals = {"novelty": Fog(), "cte": OnReading(Drift()), "reference": OnReading(seen)}
    guard = Guard(signals, Enforcer(automaton, bands))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.csv"
        drive(DriveConfig(steps=300, track=1001, guarded=True), SteersLeft(), guard=guard, log=log)
        rows = list(csv.DictReader(log.open()))
    manual = [i for i, row in enumerate(rows) if row["driver"] == "human"]
    assert manual, "the drifting ADS was stopped and the human took over"
    human_steering = {round(float(rows[i]["steering"]), 6) for i in manual}
    assert human_steering != {ADS_STEER}  # the human steers back, not like the ADS
    assert all(seen.seen[i] == ADS_STEER for i in manual)  # the signal saw the ADS's command
