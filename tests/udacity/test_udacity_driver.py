"""The Udacity ADS: the frame mapping onto the testbed's networks, the throttle law, training
on a driving_log.csv folder and loading what it wrote (refusing corrupted weights)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from PIL import Image

from deepguard.testbed.errors import ArtifactMissing, TestbedError
from deepguard.testbed.udacity.driver import (
    META_FILE,
    ThrottleLaw,
    UdacityADSMeta,
    UdacityDriver,
    network_frames,
)


def test_the_sky_and_the_bonnet_are_cropped_and_the_indicator_rows_are_blank() -> None:
    frame = np.full((160, 320, 3), 100, np.uint8)
    frame[:60] = (0, 0, 255)  # sky
    frame[135:] = (255, 0, 0)  # bonnet
    out = network_frames(frame)
    assert out.shape == (96, 96, 3)
    assert (out[:84] == 100).all()  # only the road rows are left
    assert (out[84:] == 0).all()  # cut by the testbed's preprocess


def test_network_frames_refuses_what_is_not_a_uint8_frame_batch() -> None:
    with pytest.raises(TestbedError):
        network_frames(np.zeros((160, 320), np.uint8))
    with pytest.raises(TestbedError):
        network_frames(np.zeros((1, 80, 320, 3), np.uint8), crop=(60, 25))


@given(st.floats(-1, 1), st.floats(0, 60), st.sampled_from([10.0, 30.0]))
def test_the_throttle_law_gives_throttle_or_brake_never_both(steer, speed, limit) -> None:
    s, throttle, brake = ThrottleLaw().command(steer, speed, limit)
    assert s == steer and throttle >= 0 and brake >= 0 and min(throttle, brake) == 0
    assert throttle - brake == pytest.approx(1 - steer**2 - (speed / limit) ** 2)


def test_the_limit_drops_while_faster_than_it_and_comes_back() -> None:
    law = ThrottleLaw(max_speed=30, min_speed=10)
    assert law.next_limit(31.0, 30.0) == 10.0  # downhill: slow down
    assert law.next_limit(15.0, 10.0) == 10.0  # until below the low limit
    assert law.next_limit(9.0, 10.0) == 30.0


def test_train_udacity_writes_what_serve_loads(ads_dir: Path, recording: Path) -> None:
    meta = UdacityADSMeta.model_validate(json.loads((ads_dir / META_FILE).read_text()))
    assert meta.model == "dave2" and meta.frames == 120 and meta.frame_shape == (160, 320, 3)
    assert (ads_dir / meta.weights_file).is_file()
    frame = np.asarray(Image.open(recording / "IMG" / "center_00000.jpg"))
    a, b = UdacityDriver.load(ads_dir), UdacityDriver.load(ads_dir / META_FILE)
    first = a.command(frame, speed=20.0)
    assert first == b.command(frame, speed=20.0)  # same weights, same O
    assert -1 <= first[0] <= 1 and first[1] >= 0 and first[2] >= 0


def test_a_driver_refuses_a_frame_of_another_size(ads_dir: Path) -> None:
    with pytest.raises(TestbedError, match="expected"):
        UdacityDriver.load(ads_dir).command(np.zeros((96, 96, 3), np.uint8), speed=1.0)


def test_corrupted_weights_and_missing_metadata_are_refused(ads_dir: Path, tmp_path) -> None:
    copy = tmp_path / "ads"
    copy.mkdir()
    for f in ads_dir.iterdir():
        (copy / f.name).write_bytes(f.read_bytes())
    weights = next(copy.glob("ads-*.pt"))
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(TestbedError, match="sha256"):
        UdacityDriver.load(copy)
    with pytest.raises(ArtifactMissing, match="train-udacity"):
        UdacityDriver.load(tmp_path / "nothing")
    (copy / META_FILE).write_text("{not json")
    with pytest.raises(TestbedError, match="not a Udacity ADS"):
        UdacityDriver.load(copy)


def test_chauffeur_drives_on_its_frame_history() -> None:
    from deepguard.testbed.networks import build_model

    meta = UdacityADSMeta(model="chauffeur", weights_file="-", weights_sha256="-")
    driver = UdacityDriver(build_model("chauffeur"), meta)
    frames = np.random.default_rng(0).integers(0, 255, (5, 160, 320, 3), dtype=np.uint8)
    commands = [driver.command(f, speed=12.0) for f in frames]
    driver.reset()
    assert [driver.command(f, speed=12.0) for f in frames] == commands
