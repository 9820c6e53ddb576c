"""``Monitor.score_batch`` refuses exactly the frames ``Monitor.step`` refuses, and otherwise
gives step's numbers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from monitor_synth import SHAPE, fog, road_frames

from deepguard.monitors import DetectorError, Monitor
from deepguard.specs import NOMINAL_ZONE, load_spec, shipped_spec_path

CALIBRATED = load_spec(shipped_spec_path("deepguard-calibrated"))
BASE = np.concatenate([road_frames(6, seed=21), fog(road_frames(2, seed=21))])

# what a frame can be: a nominal frame in some dtype, possibly with one bad pixel value
DTYPES = [np.uint8, np.float32, np.float64, np.int32, np.int64, np.uint16, np.float16]
BAD_VALUES = [None, np.nan, np.inf, -np.inf, -1.0, 256.0, 1e6, 2**40, -(2**40)]


@st.composite
def frames(draw: st.DrawFn) -> np.ndarray | object:
    kind = draw(st.sampled_from(["frame", "frame", "frame", "shape", "other"]))
    if kind == "other":
        return draw(st.sampled_from([None, "frame", 3, [1, 2]]))
    base = BASE[draw(st.integers(0, len(BASE) - 1))]
    if kind == "shape":
        return base[: draw(st.integers(1, SHAPE[0] - 1))]
    dtype = draw(st.sampled_from(DTYPES))
    bad = draw(st.sampled_from(BAD_VALUES))
    frame = base.astype(np.float64)
    if bad is not None:
        frame[draw(st.integers(0, SHAPE[0] - 1)), draw(st.integers(0, SHAPE[1] - 1)), 0] = bad
    with np.errstate(all="ignore"):
        return frame.astype(dtype)


@pytest.fixture(scope="module")
def monitors(trained: dict) -> dict[str, Monitor]:
    return {
        "lstm": Monitor.from_detector(trained["lstm"], CALIBRATED, horizon=2),
        "vae": Monitor.from_detector(trained["vae"], CALIBRATED),
    }


def _agree(mon: Monitor, batch: list) -> None:
    res = mon.score_batch(batch)
    mon.reset()
    verdicts = [mon.step(f) for f in batch]
    assert res.faults.tolist() == [v.fault for v in verdicts]
    for i, v in enumerate(verdicts):
        if v.fault:
            assert res.reasons[i] == v.reason and np.isnan(res.scores[i])
            assert res.bands[i] == NOMINAL_ZONE
        else:
            assert res.reasons[i] == ""
            assert res.errors[i] == pytest.approx(v.error, rel=1e-5)
            assert res.scores[i] == pytest.approx(v.score, rel=1e-5)
            assert res.bands[i] == v.zone or np.isclose(res.scores[i], mon.bands.cuts).any()


@settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(batch=st.lists(frames(), min_size=1, max_size=8))
def test_batch_faults_exactly_where_step_faults(monitors: dict, batch: list) -> None:
    """lstm: a refused frame must not enter the window, in a batch as online."""
    _agree(monitors["lstm"], batch)


@settings(
    max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(dtype=st.sampled_from(DTYPES), bad=st.sampled_from(BAD_VALUES), at=st.integers(0, 7))
def test_array_batches_agree_with_step(monitors: dict, dtype, bad, at: int) -> None:
    """One ``(N, H, W, C)`` array of one dtype, one pixel of one frame possibly bad."""
    arr = BASE.astype(np.float64)
    if bad is not None:
        arr[at, 3, 3, 1] = bad
    with np.errstate(all="ignore"):
        arr = arr.astype(dtype)
    mon = monitors["vae"]
    _agree(mon, list(arr))
    assert mon.score_batch(arr).faults.tolist() == mon.score_batch(list(arr)).faults.tolist()


def test_uint8_batch_has_no_faults_and_non_sequences_are_refused(trained: dict) -> None:
    mon = Monitor.from_detector(trained["sae"], CALIBRATED)
    res = mon.score_batch(BASE)
    assert not res.faults.any() and res.reasons == ("",) * len(BASE)
    np.testing.assert_array_equal(res.errors, trained["sae"].decision_function(BASE))
    for bad in (np.float32(3.0), 5, None):
        with pytest.raises(DetectorError, match="sequence of frames"):
            mon.score_batch(bad)  # type: ignore[arg-type]
    empty = mon.score_batch(BASE[:0])
    assert empty.errors.shape == (0,) and empty.faults.shape == (0,)


def test_the_frames_step_refuses_are_faults_in_a_batch(monitors: dict) -> None:
    good = BASE[0]
    nan = good.astype(np.float32)
    nan[1, 1, 1] = np.nan
    huge = good.astype(np.int64) + 2**40
    negative = good.astype(np.float64) - 1.0
    batch = [good, nan, huge, negative, good[:5], None, good.astype(np.float64), BASE[1]]
    res = monitors["lstm"].score_batch(batch)
    assert res.faults.tolist() == [False, True, True, True, True, True, False, False]
    assert "NaN" in res.reasons[1] and "int64" in res.reasons[2] and "outside" in res.reasons[3]
    _agree(monitors["lstm"], batch)
