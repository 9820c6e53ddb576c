"""The closed loop: requirement checks, restarts, logging, guard escalation and hand-over."""

from __future__ import annotations

import numpy as np
import pytest

from deepguard.enforcer import Enforcer, Guard, compile_spec
from deepguard.specs import Verdict
from deepguard.testbed.anomalies import AnomalyConfig, Ramp
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.loop import DriveConfig, drive
from deepguard.testbed.recording import FIELDS, read_log, read_run


class Constant:
    """A driver that always returns the same command."""

    name = "const"

    def __init__(self, steer: float, gas: float = 0.5) -> None:
        self.cmd = np.array([steer, gas, 0.0])
        self.resets = 0

    def act(self, frame: np.ndarray, speed: float) -> np.ndarray:
        assert frame.shape == (96, 96, 3)
        return self.cmd

    def reset(self) -> None:
        self.resets += 1


class BrightnessMonitor:
    """Fake monitor: the band follows how far the frame's mean is from a nominal mean."""

    def __init__(self) -> None:
        self.steps = 0

    def reset(self) -> None:
        self.steps = 0

    def step(self, frame: np.ndarray) -> Verdict:
        self.steps += 1
        d = abs(float(frame[:84].mean()) - 120.0) / 120.0
        band = 0 if d < 0.3 else 1 if d < 0.4 else 3 if d < 0.5 else 4
        return Verdict(zone=band, score=d, error=d)


def test_misbehaviour_restart_and_log(tmp_path) -> None:
    driver = Constant(steer=1.0)
    log = tmp_path / "run.csv"
    res = drive(DriveConfig(steps=200, track=1001), driver, log=log)
    assert res.misbehaved and res.misbehaviours[0].requirements[0] == "SR1"
    assert len(res.misbehaviours) >= 2  # it restarted and went on
    assert driver.resets >= 1 + len(res.misbehaviours)
    rows = read_log(log)
    assert len(rows) == 200
    assert sum(int(r["misbehaviour"]) for r in rows) == len(res.misbehaviours)
    assert sum(int(r["restart"]) for r in rows) == len(res.misbehaviours)
    assert rows[0]["model"] == "const" and rows[0]["track"] == "1001"


def test_guarded_needs_monitor_and_enforcer() -> None:
    with pytest.raises(TestbedError):
        drive(DriveConfig(steps=5, guarded=True), Constant(0.0))


def test_guard_escalates_stops_hands_over_and_reengages(spec, tmp_path) -> None:
    fog = AnomalyConfig(kind="fog", ramp=Ramp(start=20, duration=60, lo=0.0, hi=1.0))
    cfg = DriveConfig(
        steps=450, track=1002, anomaly=fog, guarded=True, human_delay=5, reengage_after=40
    )
    enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())
    log = tmp_path / "guarded.csv"
    res = drive(cfg, Constant(0.0, gas=0.3), Guard(BrightnessMonitor(), enforcer), log=log)
    assert res.max_level == 3 and res.handovers >= 1
    assert res.first_level_step[1] <= res.first_level_step[2] <= res.first_level_step[3]
    rows = read_log(log)
    drivers = [r["driver"] for r in rows]
    assert "human" in drivers  # the expert took over after the hand-over
    modes = [r["mode"] for r in rows]
    i = modes.index("manual")
    assert "disengaged" in modes[:i]
    # under manual control (fog still on) the human keeps the car on the road
    assert not any(r["violated"] for r in rows[i:])


def test_unguarded_run_is_not_edited(tmp_path) -> None:
    res = drive(DriveConfig(steps=40, track=1003), Constant(0.0, 0.2), log=tmp_path / "a.csv")
    rows = read_log(tmp_path / "a.csv")
    assert res.interventions == 0
    assert all(
        r["steering"] == r["edited_steering"] and r["throttle"] == r["edited_throttle"]
        for r in rows
    )


def test_a_raising_monitor_is_a_fault_the_guard_handles(spec, tmp_path) -> None:
    class Exploding:
        def reset(self) -> None:
            pass

        def step(self, frame: np.ndarray) -> Verdict:
            raise RuntimeError("CUDA out of memory")

    enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())
    cfg = DriveConfig(steps=30, track=1004, guarded=True)
    res = drive(cfg, Constant(0.0, 0.5), Guard(Exploding(), enforcer), log=tmp_path / "f.csv")
    run = read_run(tmp_path / "f.csv")
    assert len(run["frameId"]) == 30 and res.max_level == 3  # the fail-safe band: L3
    ads = (run["driver"] == "const") & (run["mode"] != "manual")  # the guard in charge
    assert (run["edited_throttle"][ads] == 0).all() and (run["throttle"][ads] == 0.5).all()
    # the car (at rest after the zoom-in) is stopped, disengaged and handed over
    assert res.handovers == 1 and run["driver"][-1] == "human"
    assert enforcer.audit.records[0].fault


def test_log_has_the_recorder_columns(tmp_path) -> None:
    drive(DriveConfig(steps=3, track=1005), Constant(0.0), log=tmp_path / "c.csv")
    assert tuple((tmp_path / "c.csv").read_text().splitlines()[0].split(",")) == FIELDS


def test_the_paper_spec_is_read_once_not_on_every_run(monkeypatch, tmp_path) -> None:
    import deepguard.testbed.loop as loop

    reads: list[object] = []
    real = loop.load_spec
    monkeypatch.setattr(loop, "load_spec", lambda path: reads.append(path) or real(path))
    loop.requirement_checks.cache_clear()
    for track in (1005, 1006):
        drive(DriveConfig(steps=2, track=track), Constant(0.0))
    assert len(reads) == 1
