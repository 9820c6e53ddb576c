"""Bad-input table (docs/bad-input.md), monitor and weights rows without a test elsewhere:
``Monitor.step`` fuzzed with arbitrary objects and arrays (never raises; a fault verdict exactly
for what ``check_frame`` documents as unscorable; a refused frame leaves no trace in the window
or the filter), and pickle payloads in weights files (``torch.load(weights_only=True)``: refused,
never run)."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

torch = pytest.importorskip("torch")

from deepguard.monitors import ArtifactError, GammaFitWarning, Monitor, make_detector  # noqa: E402
from deepguard.monitors.artifact import file_sha256, metadata_digest  # noqa: E402
from deepguard.specs import Verdict, load_spec, shipped_spec_path  # noqa: E402

SHAPE = (12, 16, 3)
CALIBRATED = load_spec(shipped_spec_path("deepguard-calibrated"))


def _frames(n: int, seed: int) -> np.ndarray:
    """Smooth frames with a little noise: a vertical gradient shifted per frame."""
    rng = np.random.default_rng(seed)
    rows = np.linspace(40, 200, SHAPE[0])[None, :, None, None]
    shift = rng.uniform(-20, 20, (n, 1, 1, 1))
    noise = rng.normal(0, 4, (n, *SHAPE))
    return np.clip(rows + shift + noise, 0, 255).astype(np.uint8)


GOOD = _frames(4, seed=99)


@pytest.fixture(scope="module")
def monitor() -> Monitor:
    """A tiny windowed detector (lstm, 5 frames) behind a fitted AR filter: both keep state."""
    torch.set_num_threads(1)
    detector = make_detector(
        "lstm", epochs=1, batch_size=32, val_fraction=0.3, patience=1, progress=False,
        input_shape=SHAPE, crop=(0, 0, 0, 0), resize=SHAPE[:2],
    )  # fmt: skip
    with warnings.catch_warnings():  # 36 validation errors of 1 epoch: a rough Gamma fit
        warnings.simplefilter("ignore", GammaFitWarning)
        detector.fit(_frames(120, seed=0))
        return Monitor.from_detector(detector, CALIBRATED, horizon=2)


class RaisingArrayLike:
    """Pretends to be an array and fails at every turn."""

    shape = SHAPE
    dtype = np.dtype(np.uint8)

    def __array__(self, *args: object, **kwargs: object) -> np.ndarray:
        raise RuntimeError("camera driver crashed")

    def __len__(self) -> int:
        raise RuntimeError("camera driver crashed")


right_shape_arrays = hnp.arrays(
    dtype=st.one_of(hnp.scalar_dtypes(), st.sampled_from([np.float16, np.float32, np.float64])),
    shape=st.just(SHAPE),
)
# mostly in range, sometimes one bad pixel: NaN, inf, negative, above 255
float_frames = st.tuples(
    st.sampled_from([np.float16, np.float32, np.float64]),
    st.sampled_from([None, math.nan, math.inf, -math.inf, -0.5, 255.5, 1e30]),
    st.integers(0, 3),
).map(lambda args: _with_pixel(*args))
objects = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.text(max_size=5),
    st.binary(max_size=5),
    st.lists(st.integers(0, 255), max_size=4),
    st.dictionaries(st.text(max_size=2), st.integers(), max_size=2),
    st.builds(object),
    st.just(RaisingArrayLike()),
    st.just(GOOD[0].tolist()),  # the right pixels, but a list
    st.just(np.empty(SHAPE, dtype=object)),
    st.just(GOOD[0].astype(str)),
    st.just(GOOD[:2]),  # a batch, not a frame
    st.just(GOOD[0][..., :2]),
    st.just(GOOD[0].astype(np.complex64)),
    st.just(GOOD[0].astype(bool)),
)
anything = st.one_of(
    objects,
    right_shape_arrays,
    float_frames,
    hnp.arrays(dtype=hnp.scalar_dtypes(), shape=hnp.array_shapes(min_dims=0, max_dims=4)),
)


def _with_pixel(dtype: Any, value: float | None, at: int) -> np.ndarray:
    frame = GOOD[at].astype(np.float64)
    if value is not None:
        frame[at, at, 0] = value
    with np.errstate(all="ignore"):
        return frame.astype(dtype)


def scorable(frame: object) -> bool:
    """The documented rule (deepguard.monitors.frames): an array of the detector's shape, uint8,
    or a float dtype whose pixels are all finite and within [0, 255]."""
    if not isinstance(frame, np.ndarray) or frame.shape != SHAPE:
        return False
    if frame.dtype == np.uint8:
        return True
    if frame.dtype.kind != "f":
        return False
    with np.errstate(all="ignore"):
        return bool(np.isfinite(frame).all() and frame.min() >= 0 and frame.max() <= 255)


@settings(max_examples=150, deadline=None, suppress_health_check=list(HealthCheck))
@given(frame=anything)
def test_monitor_step_never_raises_and_faults_exactly_on_unscorable_input(
    monitor: Monitor, frame: object
) -> None:
    monitor.reset()
    before = [monitor.step(f) for f in GOOD[:2]]
    verdict = monitor.step(frame)  # type: ignore[arg-type]
    assert type(verdict) is Verdict
    if scorable(frame):
        assert not verdict.fault and math.isfinite(verdict.score)
        assert 0 <= verdict.zone < len(monitor.bands.zones)
        return
    assert verdict.fault and verdict.reason and math.isnan(verdict.score)
    assert verdict.zone == 0  # the enforcer raises a fault to the spec's fault band
    # the refused input entered neither the frame window nor the filter
    after = [monitor.step(f) for f in GOOD[2:]]
    monitor.reset()
    reference = [monitor.step(f) for f in GOOD]
    assert [v.score for v in before + after] == [v.score for v in reference]


# -- pickle payloads in weights files ------------------------------------------------------


class Payload:
    """Unpickling this object runs ``exec``: it writes ``marker``."""

    def __init__(self, marker: Path) -> None:
        self.marker = str(marker)

    def __reduce__(self) -> tuple[Any, tuple[str]]:
        return (exec, (f"open({self.marker!r}, 'w').write('pwned')",))


def _plant(path: Path, marker: Path, wrap: Any = lambda payload: {"weight": payload}) -> None:
    """Write a torch checkpoint holding the payload; prove it is live (unsafe load runs it)."""
    torch.save(wrap(Payload(marker)), path)
    torch.load(path, weights_only=False)  # the control: an unsafe load runs the payload
    assert marker.exists()
    marker.unlink()


def test_a_pickle_payload_in_monitor_weights_is_refused_and_never_runs(
    monitor: Monitor, tmp_path: Path
) -> None:
    folder = monitor.save(tmp_path / "m")
    marker = tmp_path / "pwned"
    _plant(folder / "weights.pt", marker)
    # a careful forger: both hashes recomputed, so only weights_only stands in the way
    meta = json.loads((folder / "monitor.json").read_text())
    meta["weights_sha256"] = file_sha256(folder / "weights.pt")
    meta["metadata_sha256"] = metadata_digest(meta)
    (folder / "monitor.json").write_text(json.dumps(meta))
    with pytest.raises(ArtifactError, match="cannot load weights"):
        Monitor.load(folder)
    assert not marker.exists()


def test_a_pickle_payload_in_ads_weights_is_refused_and_never_runs(tmp_path: Path) -> None:
    from deepguard.testbed.errors import TestbedError
    from deepguard.testbed.models import load_model, model_path

    marker = tmp_path / "pwned"
    path = model_path("dave2", tmp_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    _plant(path, marker, wrap=lambda p: {"name": "dave2", "state_dict": p, "stats": {}})
    with pytest.raises(TestbedError, match="cannot load the dave2 weights.*Weights only load"):
        load_model("dave2", tmp_path)
    assert not marker.exists()
