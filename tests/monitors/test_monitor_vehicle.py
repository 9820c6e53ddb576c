"""Vehicle-state signals: each stage's quantity, bad readings as faults, bands from nominal runs
(the zero-inflated Gamma rule) and save/load."""

from __future__ import annotations

import doctest
import importlib
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from deepguard.monitors import (
    ArtifactError,
    CalibrationError,
    CrossTrackError,
    DriftRate,
    HeadingError,
    SignalError,
    SignalMonitor,
    SteeringOscillation,
    TimeToLineCrossing,
    VehicleReading,
    calibrate,
    calibrate_signal,
    reading_from_state,
)
from deepguard.specs import ResolvedBands, Signal

HALF = 40 / 6
BASE = VehicleReading(
    cte=0.0, heading_error=0.0, speed=10.0, steering=0.0, dt=0.02, lane_half_width=HALF
)
STAGES = (CrossTrackError, DriftRate, TimeToLineCrossing, HeadingError, SteeringOscillation)
dts = st.floats(0.005, 0.5)
speeds = st.floats(0.05, 5.0)  # lateral speed, m/s


def readings(ctes: list[float], dt: float) -> list[VehicleReading]:
    return [BASE._replace(cte=c, dt=dt) for c in ctes]


@given(start=st.floats(0.05, HALF - 0.1), v=speeds, dt=dts, left=st.booleans())
def test_tlc_is_infinite_when_moving_away_from_the_nearer_edge(
    start: float, v: float, dt: float, left: bool
) -> None:
    sign = 1.0 if left else -1.0  # which side of the centreline the car is on
    tlc = TimeToLineCrossing()
    ctes = [sign * start, sign * max(start - v * dt, 1e-3)]  # back towards the centre
    scores = [tlc.update(r) for r in readings(ctes, dt)]
    assert tlc.raw == math.inf and scores[-1] == 0.0


@given(start=st.floats(0.0, 2.0), v=speeds, dt=dts, left=st.booleans())
def test_tlc_is_finite_and_decreasing_when_approaching_at_constant_speed(
    start: float, v: float, dt: float, left: bool
) -> None:
    sign = 1.0 if left else -1.0
    n = 6
    ctes = [sign * (start + v * dt * i) for i in range(n)]
    assume(abs(ctes[-1]) < HALF - 1e-3)
    tlc, values = TimeToLineCrossing(), []
    for r in readings(ctes, dt):
        tlc.update(r)
        values.append(tlc.raw)
    assert values[0] == math.inf  # no lateral speed known on the first reading
    assert all(math.isfinite(t) for t in values[1:])
    assert all(b < a for a, b in zip(values[1:], values[2:]))
    expected = (HALF - abs(ctes[-1])) / v  # distance to the nearer edge / lateral speed
    assert values[-1] == pytest.approx(expected, rel=1e-6)


@given(past=st.floats(0.0, 3.0), dt=dts)
def test_tlc_is_zero_on_or_past_the_edge_and_scores_the_most(past: float, dt: float) -> None:
    tlc = TimeToLineCrossing()
    score = tlc.update(BASE._replace(cte=-(HALF + past), dt=dt))
    assert tlc.raw == 0.0 and score == pytest.approx(1.0 / dt)


@given(ctes=st.lists(st.floats(-HALF, HALF), min_size=2, max_size=20), dt=dts)
def test_drift_rate_sign_follows_the_distance_to_the_centreline(
    ctes: list[float], dt: float
) -> None:
    drift = DriftRate()
    for i, r in enumerate(readings(ctes, dt)):
        score = drift.update(r)
        if i == 0:
            assert drift.raw == 0.0
            continue
        grow = abs(ctes[i]) - abs(ctes[i - 1])
        assert np.sign(drift.raw) == np.sign(grow)  # positive: drifting away from the centre
        assert drift.raw == pytest.approx(grow / dt)
        assert score == max(drift.raw, 0.0)


def brute_sign_changes(values: list[float], deadband: float) -> int:
    signs = [v > 0 for v in values if abs(v) > deadband]
    return sum(a != b for a, b in zip(signs, signs[1:]))


@given(
    steering=st.lists(st.one_of(st.just(0.0), st.floats(-1.0, 1.0)), min_size=1, max_size=60),
    window=st.integers(2, 12),
    deadband=st.sampled_from([0.0, 0.05]),
)
def test_oscillation_counts_sign_changes_exactly(
    steering: list[float], window: int, deadband: float
) -> None:
    osc = SteeringOscillation(window=window, deadband=deadband)
    for i, s in enumerate(steering):
        score = osc.update(BASE._replace(steering=s))
        assert score == brute_sign_changes(steering[max(0, i + 1 - window) : i + 1], deadband)


@given(steering=st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=30), window=st.integers(2, 8))
def test_oscillation_std_is_the_std_of_the_window(steering: list[float], window: int) -> None:
    osc = SteeringOscillation(window=window, measure="std")
    for i, s in enumerate(steering):
        score = osc.update(BASE._replace(steering=s))
        assert score == pytest.approx(np.std(steering[max(0, i + 1 - window) : i + 1]), abs=1e-12)


@given(angle=st.floats(-20.0, 20.0))
def test_heading_error_is_wrapped(angle: float) -> None:
    score = HeadingError().update(BASE._replace(heading_error=angle))
    assert 0.0 <= score <= math.pi
    assert math.cos(score) == pytest.approx(math.cos(angle), abs=1e-9)


def test_reset_forgets_the_previous_reading() -> None:
    tlc = TimeToLineCrossing()
    tlc.update(BASE._replace(cte=1.0))
    tlc.update(BASE._replace(cte=1.1))
    assert math.isfinite(tlc.raw)
    tlc.reset()
    tlc.update(BASE._replace(cte=1.2))
    assert tlc.raw == math.inf


#: The fields each stage reads: a broken field faults exactly the stages that read it.
READS = {
    CrossTrackError: {"cte"},
    DriftRate: {"cte", "dt"},
    TimeToLineCrossing: {"cte", "dt", "lane_half_width"},
    HeadingError: {"heading_error"},
    SteeringOscillation: {"steering"},
}
BROKEN = [
    ("cte", math.nan),
    ("cte", math.inf),
    ("cte", "0.1"),
    ("cte", True),
    ("dt", 0.0),
    ("dt", -0.02),
    ("lane_half_width", 0.0),
    ("heading_error", math.nan),
    ("steering", None),
]


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("field, value", BROKEN)
def test_a_broken_field_is_a_fault_verdict_of_the_stages_reading_it(
    stage: type, field: str, value: object
) -> None:
    mon = SignalMonitor(stage(), ResolvedBands(cuts=(1.0,), zones=("N", "HIGH")))
    assert not mon.step(BASE).fault
    verdict = mon.step(BASE._replace(**{field: value}))
    assert verdict.fault == (field in READS[stage])
    if verdict.fault:
        assert math.isnan(verdict.score) and field in verdict.reason


@pytest.mark.parametrize("stage", STAGES)
@pytest.mark.parametrize("junk", [None, {"cte": 0.0}, (0.0, 0.0), "reading"])
def test_something_else_than_a_reading_is_a_fault_verdict(stage: type, junk: object) -> None:
    verdict = SignalMonitor(stage(), ResolvedBands(cuts=(1.0,), zones=("N", "B1"))).step(junk)
    assert verdict.fault and "VehicleReading" in verdict.reason


@given(junk=st.one_of(st.none(), st.integers(), st.text(), st.lists(st.floats()), st.floats()))
def test_step_never_raises(junk: object) -> None:
    for stage in STAGES:
        assert (
            SignalMonitor(stage(), ResolvedBands(cuts=(1.0,), zones=("N", "B1"))).step(junk).fault
        )


def test_step_without_bands_is_a_fault_not_a_made_up_zone() -> None:
    verdict = SignalMonitor(CrossTrackError()).step(BASE)
    assert verdict.fault and "no bands" in verdict.reason


def test_rate_stages_restart_after_a_bad_reading() -> None:
    tlc = TimeToLineCrossing()
    mon = SignalMonitor(tlc, ResolvedBands(cuts=(1.0,), zones=("N", "B1")))
    mon.step(BASE._replace(cte=1.0))
    assert mon.step(BASE._replace(cte=math.nan)).fault
    mon.step(BASE._replace(cte=3.0))  # a jump across the gap is not a lateral speed
    assert tlc.raw == math.inf


# ---------------------------------------------------------------- calibration
def nominal_cte(n: int = 400, seed: int = 0) -> np.ndarray:
    return np.abs(np.random.default_rng(seed).normal(0.0, 0.4, n)) + 1e-3


def test_far_bands_of_positive_scores_are_the_autoencoders_gamma() -> None:
    scores = nominal_cte()
    mon = SignalMonitor(CrossTrackError())
    bands = mon.fit_bands(scores, far={"B1": 0.05, "B2": 0.01})
    cal = calibrate(scores, far=[0.05, 0.01])
    assert bands.cuts == pytest.approx([t for _, t in cal.thresholds], rel=1e-12)
    assert bands.zones == ("N", "B1", "B2") and bands.source == "far"
    assert mon.calibration is not None and mon.calibration.empirical_far[0] == pytest.approx(
        0.05, abs=0.03
    )


def test_zero_inflated_rule_gives_the_requested_false_alarm_rate() -> None:
    rng = np.random.default_rng(1)
    scores = np.where(rng.random(4000) < 0.6, 0.0, rng.gamma(3.0, 0.2, 4000))
    mon = SignalMonitor(TimeToLineCrossing())
    bands = mon.fit_bands(scores, far={"B1": 0.05})
    assert np.mean(scores >= bands.cuts[0]) == pytest.approx(0.05, abs=0.01)
    positive = scores[scores > 0]
    q = positive.size / scores.size
    assert bands.cuts[0] == pytest.approx(calibrate(positive, far=0.05 / q).thresholds[0][1])


def test_all_zero_nominal_scores_are_refused_with_the_rule() -> None:
    mon = SignalMonitor(DriftRate())
    with pytest.raises(CalibrationError, match="all 300 nominal scores are 0"):
        mon.fit_bands(np.zeros(300), far={"B1": 0.05})
    bands = mon.fit_bands(np.zeros(300), cuts={"B1": 0.5})  # absolute cuts still work
    assert bands.cuts == (0.5,) and mon.calibration is not None
    assert mon.calibration.scale == "error" and mon.calibration.n_positive == 0


def test_far_above_the_positive_fraction_is_refused() -> None:
    scores = np.r_[np.zeros(970), np.linspace(0.1, 1.0, 30)]
    with pytest.raises(CalibrationError, match="above 0 on only 0.03"):
        calibrate_signal(scores, [0.05])


@pytest.mark.parametrize(
    "scores, match",
    [
        ([0.1, math.nan] * 20, "not finite"),
        ([0.1, -0.2] * 20, "< 0"),
        ([], "no nominal scores"),
        ([0.0] * 90 + [0.1 + i for i in range(10)], "need at least 20"),
    ],
)
def test_unusable_nominal_scores_are_refused(scores: list[float], match: str) -> None:
    with pytest.raises(CalibrationError, match=match):
        calibrate_signal(scores, [0.05])


def test_fit_bands_takes_a_spec_signal_and_per_run_scores() -> None:
    runs = [nominal_cte(150, seed=s) for s in range(3)]
    mon = SignalMonitor(CrossTrackError())
    bands = mon.fit_bands(runs, signal=Signal(scale="far", cuts={"WIDE": 0.05}))
    assert bands.cuts[0] == pytest.approx(calibrate(np.concatenate(runs), 0.05).thresholds[0][1])
    with pytest.raises(CalibrationError, match="exactly one"):
        mon.fit_bands(runs, cuts={"B1": 1.0}, far={"B1": 0.05})
    with pytest.raises(CalibrationError, match="invalid cuts"):
        mon.fit_bands(runs, cuts={"B1": 1.0, "B2": 0.5})


# ---------------------------------------------------------------- persistence
def drive(n: int = 120) -> list[VehicleReading]:
    t = np.arange(n) * 0.02
    return [
        BASE._replace(
            cte=float(2 * np.sin(c)),
            heading_error=float(0.1 * np.cos(c)),
            steering=float(np.sin(5 * c)),
        )
        for c in t * 3
    ]


@pytest.mark.filterwarnings("ignore::deepguard.monitors.GammaFitWarning")
@pytest.mark.parametrize("stage", [*STAGES, lambda: SteeringOscillation(7, "std", 0.01)])
def test_save_load_round_trip_gives_the_same_verdicts(stage, tmp_path) -> None:
    mon = SignalMonitor(stage(), name="sig")
    series = drive()
    nominal = mon.score_batch(series).scores
    mon.fit_bands(np.r_[nominal, np.linspace(0.01, 1.0, 40)], far={"B1": 0.2, "B2": 0.05})
    before = [mon.step(r) for r in series]
    loaded = SignalMonitor.load(mon.save(tmp_path / "sig"))
    after = [loaded.step(r) for r in series]
    assert before == after and loaded.name == "sig" and loaded.bands == mon.bands
    assert loaded.stage.config() == mon.stage.config()
    assert loaded.calibration == mon.calibration and loaded.spec_signal == mon.spec_signal


def test_score_batch_matches_step_and_flags_the_same_inputs() -> None:
    mon = SignalMonitor(DriftRate(), ResolvedBands(cuts=(0.5,), zones=("N", "B1")))
    series = drive(40)
    series[7] = series[7]._replace(cte=math.nan)
    batch = mon.score_batch(series)
    mon.reset()
    stepped = [mon.step(r) for r in series]
    assert batch.faults.tolist() == [v.fault for v in stepped]
    ok = ~batch.faults
    assert batch.scores[ok].tolist() == [v.score for v in stepped if not v.fault]
    assert batch.zones[ok].tolist() == [v.zone for v in stepped if not v.fault]
    assert batch.zones[7] == -1 and batch.reasons[7]


def test_edited_or_unknown_signal_file_is_refused(tmp_path) -> None:
    mon = SignalMonitor(SteeringOscillation(window=5))
    mon.fit_bands(np.linspace(0.1, 2.0, 100), far={"B1": 0.05})
    folder = mon.save(tmp_path / "osc")
    path = folder / "signal.json"
    raw = json.loads(path.read_text())
    raw["bands"]["cuts"] = [9.0]
    path.write_text(json.dumps(raw))
    with pytest.raises(ArtifactError, match="edited"):
        SignalMonitor.load(folder)
    with pytest.raises(ArtifactError, match="no signal.json"):
        SignalMonitor.load(tmp_path / "missing")


def test_stage_parameters_are_checked() -> None:
    for bad in ({"window": 1}, {"window": 2.5}, {"measure": "max"}, {"deadband": -1.0}):
        with pytest.raises(SignalError):
            SteeringOscillation(**bad)
    with pytest.raises(SignalError, match="not a signal stage"):
        SignalMonitor(object())  # type: ignore[arg-type]


def test_reading_from_the_testbeds_vehicle_state() -> None:
    from deepguard.testbed.sim import FPS, ROAD_HALF_WIDTH, VehicleState

    state = VehicleState(
        x=1.0,
        y=2.0,
        heading=0.3,
        speed=12.5,
        cte=-0.7,
        heading_error=0.05,
        progress=10,
        wheels_on_road=4,
    )
    r = reading_from_state(state, np.float32(-0.25), 1 / FPS, ROAD_HALF_WIDTH)
    assert r == VehicleReading(-0.7, 0.05, 12.5, -0.25, 0.02, ROAD_HALF_WIDTH)
    assert all(type(v) is float for v in r)


def test_vehicle_signals_import_neither_torch_nor_the_testbed() -> None:
    code = (
        "import sys, deepguard.monitors.vehicle, deepguard.monitors.signals; "
        "print(sorted(m for m in ('torch', 'deepguard.testbed') if m in sys.modules))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("name", ["signals", "signal_calibration", "vehicle"])
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(f"deepguard.monitors.{name}")
    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0
