"""The highway ADS wrapper: commands in the pedal space, behaviour cloning that learns, and
MC-dropout on its network through deepguard.monitors.uncertainty."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepguard.monitors.uncertainty import MCDropout
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.highway.ads import CnnDriver, build_cnn, preprocess, targets, train_cnn
from deepguard.testbed.highway.data import collect_expert


def obs(value: int = 0) -> dict:
    return {"camera": np.full((96, 96, 2), value, np.uint8), "radar": np.zeros(3, np.float32)}


def test_commands_are_pedals() -> None:
    torch.manual_seed(0)
    command = CnnDriver(build_cnn()).act(obs(100))
    steer, throttle, brake = command
    assert -1 <= steer <= 1 and 0 <= throttle <= 1 and 0 <= brake <= 1
    assert throttle == 0 or brake == 0


def test_bad_observation_is_refused() -> None:
    with pytest.raises(TestbedError):
        preprocess(np.zeros((96, 96, 3), np.uint8))


def test_behaviour_cloning_fits_the_expert() -> None:
    data = collect_expert(seeds=(1, 2), steps=40)
    labels = targets(data["actions"], 3.0, 6.0)
    model, stats = train_cnn(data["camera"], data["radar"], labels)
    baseline = float(np.mean((labels - labels.mean(0)) ** 2))
    assert stats["loss"] < baseline  # better than predicting the mean command


def test_mc_dropout_applies_to_the_ads() -> None:
    torch.manual_seed(1)
    model = build_cnn().eval()
    stage = MCDropout(model, preprocess, passes=8, output_index=1, seed=0)
    assert stage.shared_layers == 1  # the camera trunk runs once per frame
    first = stage.update(obs(120))
    stage.reset()
    assert first > 0 and stage.update(obs(120)) == first
    assert not model.training
