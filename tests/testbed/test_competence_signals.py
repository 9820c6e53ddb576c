"""The testbed's ``reference`` and ``risk`` signals: map readings in the loop and replayed from
a log, a v2 guard naming them, and the leave-one-anomaly-out split of the risk training."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.monitors.reference import MapReading, ReferenceDisagreement
from deepguard.monitors.signals import SignalMonitor
from deepguard.specs import Verdict
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.guard_builder import GuardMonitors, build_guard
from deepguard.testbed.guards import TESTBED_SIGNALS, load_guard, vehicle_stage
from deepguard.testbed.risk_training import (
    effects_of,
    loao_keys,
    risk_labels,
    train_risk_models,
)

KINDS = ("fog", "rain", "snow", "night", "rain+fog", None)


@given(kinds=st.lists(st.sampled_from(KINDS), min_size=1, max_size=12))
def test_the_loao_split_never_trains_on_the_held_out_kind(kinds: list[str | None]) -> None:
    runs = {f"r{i}": (kind, {}) for i, kind in enumerate(kinds)}
    for held_out in ("fog", "rain", "snow", "night"):
        keys = loao_keys(runs, held_out)
        assert all(held_out not in effects_of(runs[k][0]) for k in keys)
        # and every run sharing no effect with it is kept (nominal runs included)
        assert len(keys) == sum(held_out not in effects_of(k) for k in kinds)


@given(flags=st.lists(st.booleans(), max_size=60), horizon=st.integers(1, 20))
def test_a_label_says_a_misbehaviour_starts_within_the_horizon(
    flags: list[bool], horizon: int
) -> None:
    labels = risk_labels(np.array(flags, bool), horizon)
    for t in range(len(flags)):
        assert labels[t] == any(flags[t + 1 : t + 1 + horizon])


def aware_with(tmp_path: Path, signal: str) -> str:
    """The shipped combined guard with ``cte`` replaced by ``signal``."""
    spec = Path("specs/deepguard-aware.yaml").read_text()
    text = spec.replace("name: deepguard-aware", f"name: aware-{signal}")
    (tmp_path / f"{signal}.yaml").write_text(text.replace("cte", signal))
    return str(tmp_path / f"{signal}.yaml")


def test_a_v2_guard_names_reference_and_risk_as_vehicle_signals(tmp_path: Path) -> None:
    assert {"reference", "risk"} <= set(TESTBED_SIGNALS)
    plan = load_guard(aware_with(tmp_path, "reference"))  # risk: the slow test below
    assert plan.vehicle_signals == ("reference",)
    assert vehicle_stage("reference").kind == "reference_disagreement"
    with pytest.raises(TestbedError, match="trained risk model"):
        vehicle_stage("risk")


class Calm:
    bands = None

    def reset(self) -> None:
        pass

    def step(self, frame: object) -> Verdict:
        return Verdict(zone=0, score=0.0, error=0.0)


def guarded_drive(tmp_path: Path, steps: int = 25) -> tuple[list[object], dict, SignalMonitor]:
    from deepguard.testbed.loop import DriveConfig, drive
    from deepguard.testbed.models import ADSDriver, build_model
    from deepguard.testbed.recording import read_run

    seen: list[object] = []
    monitor = SignalMonitor(ReferenceDisagreement(), name="reference")
    monitor.fit_bands(np.zeros(10), cuts={"B1": 10.0, "B2": 11.0, "B3": 12.0})

    class Recording:
        bands = monitor.bands

        def reset(self) -> None:
            monitor.reset()

        def step(self, reading: object) -> Verdict:
            seen.append(reading)
            return monitor.step(reading)

    plan = load_guard(aware_with(tmp_path, "reference"))
    guard = build_guard(plan, GuardMonitors(Calm(), {"reference": Recording()}, rebanded=False))
    cfg = DriveConfig(track=1001, steps=steps, guarded=True)
    drive(cfg, ADSDriver(build_model("dave2"), "dave2"), guard, log=tmp_path / "run.csv")
    return seen, read_run(tmp_path / "run.csv"), monitor


def test_the_loop_gives_a_reference_guard_map_readings_and_a_replay_gives_the_same(
    tmp_path: Path,
) -> None:
    from deepguard.testbed.reference_readings import map_readings_of

    seen, log, monitor = guarded_drive(tmp_path)
    assert len(seen) == 25 and all(isinstance(r, MapReading) for r in seen)
    assert all(r.path.shape[0] >= 2 for r in seen)
    replayed = map_readings_of(log)
    assert [r.cte for r in replayed] == pytest.approx([r.cte for r in seen], abs=1e-3)
    offline = monitor.score_batch(replayed).scores
    assert log["score_reference"] == pytest.approx(offline, abs=1e-4)


@pytest.mark.slow
def test_train_risk_models_on_recorded_runs_holds_out_each_kind(tmp_path: Path) -> None:
    from deepguard.monitors.risk_model import RiskTrainingConfig

    assert load_guard(aware_with(tmp_path, "risk")).vehicle_signals == ("risk",)
    _, log, _ = guarded_drive(tmp_path, steps=120)
    flags = np.zeros(len(log["misbehaviour"]), int)
    flags[[60, 110]] = 1  # two onsets, whatever the untrained ADS did
    runs = {
        "fog@1/track1": ("fog", {**log, "misbehaviour": flags}),
        "rain@1/track1": ("rain", {**log, "misbehaviour": flags}),
        "nominal/track1": (None, log | {"misbehaviour": np.zeros_like(flags)}),
    }
    config = RiskTrainingConfig(windows=(5,), horizon=20, epochs=2, hidden=4)
    models = train_risk_models(config, runs, ("fog", "rain"), folder=tmp_path / "models")
    assert models["fog"].meta.trained_on["kinds"] == ["None", "rain"]
    assert models["rain"].meta.trained_on["kinds"] == ["None", "fog"]
    assert (tmp_path / "models" / "fog" / "risk.json").is_file()
    with pytest.raises(TestbedError, match="no misbehaviour"):
        train_risk_models(config, {"n": runs["nominal/track1"]}, ("fog",))


@given(index=st.integers(0, 7), frac=st.floats(0.0, 1.0), ahead=st.floats(1.0, 60.0))
def test_the_centreline_ahead_starts_at_the_projection_and_wraps_past_the_start(
    index: int, frac: float, ahead: float
) -> None:
    from deepguard.testbed.reference_readings import path_ahead
    from deepguard.testbed.sim import Track

    square = [(0, 0), (5, 0), (10, 0), (10, 5), (10, 10), (5, 10), (0, 10), (0, 5)]
    track = Track(np.array([[0, 0, x, y] for x, y in square], dtype=float))
    start = track.xy[index] + track.seg[index] * frac
    path = path_ahead(track, *start, index, ahead=ahead)
    assert path[0] == pytest.approx(start)
    steps = np.hypot(*np.diff(path, axis=0).T)
    assert steps.sum() >= min(ahead, track.length) - 1e-9  # long enough, around the corner
    assert (steps <= 5.0 + 1e-9).all()  # consecutive centreline points only


def test_signal_inputs_give_map_readings_only_to_the_map_signals() -> None:
    from deepguard.monitors.vehicle import VehicleReading
    from deepguard.testbed.guards import signal_inputs

    log = {
        "track": np.array([3, 3]),
        "steering": np.array([0.0, 0.1]),
        "edited_steering": np.array([0.0, 0.1]),
        "edited_throttle": np.array([0.5, 0.5]),
        "edited_brake": np.zeros(2),
        "restart": np.zeros(2),
        "cte": np.zeros(2),
        "heading_error": np.zeros(2),
        "speed": np.zeros(2),
    }
    assert all(isinstance(r, MapReading) for r in signal_inputs("reference", log))
    assert all(type(r) is VehicleReading for r in signal_inputs("cte", log))
