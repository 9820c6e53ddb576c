"""ADS models: shapes, augmentation labels, tiny training run, weights_only checkpoints."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from deepguard.testbed.data import CollectConfig, collect
from deepguard.testbed.errors import ArtifactMissing, TestbedError
from deepguard.testbed.models import (
    MODEL_NAMES,
    SEQ_LEN,
    ADSDriver,
    TrainConfig,
    _augment,
    _sequences,
    build_model,
    load_model,
    model_path,
    preprocess,
    train_ads,
)


@pytest.mark.parametrize("name", MODEL_NAMES)
def test_forward_shapes(name: str) -> None:
    m = build_model(name).eval()
    x = torch.zeros(3, SEQ_LEN, 3, 84, 96) if name == "chauffeur" else torch.zeros(3, 3, 84, 96)
    assert m(x).shape == (3,)


def test_unknown_model() -> None:
    with pytest.raises(TestbedError):
        build_model("alexnet")


def test_preprocess_crops_indicator_bar() -> None:
    f = np.zeros((96, 96, 3), np.uint8)
    f[84:] = 255
    x = preprocess(f)
    assert x.shape == (3, 84, 96) and x.max() == 0.0


def test_flip_negates_steering() -> None:
    x = torch.rand(64, 3, 84, 96)
    y = torch.full((64,), 0.3)
    cfg = TrainConfig(max_shift=0, brightness=0.0)
    xa, ya = _augment(x, y, cfg, torch.Generator().manual_seed(0))
    flipped = (ya < 0).numpy()
    assert 0 < flipped.sum() < 64
    assert torch.equal(xa[flipped], x[flipped].flip(-1))
    assert torch.equal(xa[~flipped], x[~flipped])


def test_sequences_stay_on_one_track() -> None:
    track = np.array([1, 1, 1, 1, 1, 2, 2])
    step = np.array([50, 52, 54, 56, 58, 50, 52])
    seq = _sequences(track, step)
    assert seq.shape[1] == SEQ_LEN and len(seq) == 7
    assert list(seq[4]) == [1, 2, 3, 4]
    assert all(len(set(track[row])) == 1 for row in seq)


@pytest.mark.parametrize("name", ["dave2", "chauffeur"])
def test_tiny_training_saves_and_loads(name: str, tmp_path) -> None:
    data = collect(CollectConfig(seeds=(3,), steps=60, every=2), save=False, progress=False)
    cfg = TrainConfig(epochs=1, batch_size=16, threads=1)
    model, stats = train_ads(name, data, cfg, cache=tmp_path, progress=False)
    assert np.isfinite(stats["train_loss"]) and model_path(name, tmp_path).exists()
    loaded = load_model(name, tmp_path)
    x = torch.from_numpy(preprocess(data["frames"][:2]))
    if name == "chauffeur":
        x = x.unsqueeze(1).repeat(1, SEQ_LEN, 1, 1, 1)
    with torch.inference_mode():
        assert torch.allclose(loaded(x), model(x))
    drv = ADSDriver(loaded, name)
    cmd = drv.act(data["frames"][0], speed=5.0)
    assert cmd.shape == (3,) and -1 <= cmd[0] <= 1 and cmd[1] > 0


def test_missing_weights(tmp_path) -> None:
    with pytest.raises(ArtifactMissing):
        load_model("epoch", tmp_path)


def test_corrupt_or_foreign_ads_weights_give_a_testbed_error(tmp_path) -> None:
    """A truncated checkpoint or the weights of another architecture: one TestbedError naming
    the file, never a raw torch error."""
    import pytest
    import torch

    from deepguard.testbed.errors import TestbedError
    from deepguard.testbed.models import build_model, load_model, model_path

    path = model_path("dave2", tmp_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(b"PK\x03\x04 truncated")
    with pytest.raises(TestbedError, match="cannot load the dave2 weights"):
        load_model("dave2", tmp_path)
    torch.save({"state_dict": build_model("epoch").state_dict()}, path)
    with pytest.raises(TestbedError, match=str(path.name)):
        load_model("dave2", tmp_path)
