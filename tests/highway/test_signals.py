"""The highway signals through the monitors' own API: SignalMonitor stages for TTC and
headway, the lateral offset by CrossTrackError, FAR calibration on nominal scores, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deepguard.monitors.signals import SignalMonitor
from deepguard.specs import Signal
from deepguard.testbed.highway.env import HighwayState
from deepguard.testbed.highway.signals import (
    HighwayReading,
    TimeHeadway,
    TimeToCollision,
    reading_of,
    vehicle_monitor,
)

INF = math.inf


def reading(**kw: float) -> HighwayReading:
    base = dict(
        cte=0.0,
        heading_error=0.0,
        speed=25.0,
        steering=0.0,
        dt=0.2,
        lane_half_width=2.0,
        gap=INF,
        closing_speed=0.0,
        ttc=INF,
        headway=INF,
    )
    return HighwayReading(**{**base, **kw})


def test_inverse_times() -> None:
    ttc, headway = TimeToCollision(), TimeHeadway()
    assert ttc.update(reading(ttc=4.0)) == 0.25 and ttc.raw == 4.0
    assert ttc.update(reading()) == 0.0 and headway.update(reading()) == 0.0
    assert ttc.update(reading(ttc=0.0)) == 1.0 / ttc.floor  # a collision is finite


def test_unusable_readings_fault_never_raise() -> None:
    mon = vehicle_monitor("ttc")
    mon.fit_bands(np.linspace(0, 0.2, 100), signal=Signal(scale="error", cuts={"B1": 0.25}))
    assert mon.step(reading(ttc=float("nan"))).fault
    assert mon.step({"no": "reading"}).fault
    assert mon.step(reading(ttc=2.0)).zone == 1


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_far_calibration_on_nominal_runs() -> None:
    rng = np.random.default_rng(0)
    nominal = [
        [reading(ttc=t) for t in rng.uniform(4.0, 30.0, 300)] + [reading()] * 100 for _ in range(3)
    ]
    mon = vehicle_monitor("ttc")
    scores = [mon.score_batch(run).scores for run in nominal]
    bands = mon.fit_bands(scores, far={"B1": 0.05})
    far = float(np.mean(np.concatenate(scores) >= bands.cuts[0]))
    assert 0.02 < far < 0.09  # the zero-inflated Gamma's cut, measured on the same runs
    assert mon.calibration.positive_fraction == pytest.approx(0.75)


def test_offset_is_the_cross_track_error_stage() -> None:
    mon = vehicle_monitor("offset")
    state = HighwayState(20.0, -0.6, 0.0, INF, 0.0, INF, INF, False, True)
    r = reading_of(state, 0.1, 0.2, 2.0)
    assert isinstance(mon, SignalMonitor) and mon.stage.update(r) == pytest.approx(0.6)


@pytest.mark.filterwarnings("ignore::UserWarning")
def test_camera_novelty_through_the_monitor_api() -> None:
    """The camera monitors apply: a detector trained on rendered frames scores the current
    frame of an observation (CameraView), a fog-veiled view above the nominal ones."""
    from deepguard.monitors import Monitor, make_detector
    from deepguard.testbed.anomalies import Ramp
    from deepguard.testbed.highway.anomalies import Anomaly, AnomalySpec
    from deepguard.testbed.highway.data import collect_expert
    from deepguard.testbed.highway.signals import CameraView, current_frame

    data = collect_expert(seeds=(1, 2), steps=60)
    frames = np.asarray([current_frame({"camera": c}) for c in data["camera"]])
    det = make_detector(
        "sae", crop=(0, 0, 0, 0), resize=(24, 24), epochs=3, val_fraction=0.5, progress=False
    )
    det.fit(frames)
    monitor = CameraView(Monitor.from_detector(det, Signal(scale="far", cuts={"B1": 0.05})))
    fog = Anomaly(AnomalySpec(kind="fog"), Ramp(start=0, duration=1), seed=0)
    camera = data["camera"][-1]
    veiled = np.stack([fog.view(camera[..., i], 5) for i in range(2)], axis=-1)
    monitor.reset()
    calm = monitor.step({"camera": camera})
    monitor.reset()
    foggy = monitor.step({"camera": veiled})
    assert not calm.fault and foggy.score > calm.score and foggy.zone == 1
