"""ADS-uncertainty signals: MC-dropout (seeded, batched T passes, dropout-only train mode) and a
deep ensemble, on tiny torch models and small frames; refusals, faults and save/load."""

from __future__ import annotations

import copy
import doctest
import math

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from deepguard.monitors import (
    ArtifactError,
    DeepEnsemble,
    MCDropout,
    SignalError,
    SignalMonitor,
)
from deepguard.specs import ResolvedBands

BANDS = ResolvedBands(cuts=(0.05, 0.2), zones=("N", "B1", "B2"))
FRAME = np.random.default_rng(0).integers(0, 255, (8, 8, 3), dtype=np.uint8)


def scale(frame: np.ndarray) -> np.ndarray:
    """Module-level preprocess (its name is saved): HWC uint8 → CHW float32 in [0, 1]."""
    return np.moveaxis(np.asarray(frame).astype(np.float32) / 255.0, -1, 0)


def other_scale(frame: np.ndarray) -> np.ndarray:
    return scale(frame)


def tiny(seed: int = 0, dropout: float | None = 0.5) -> torch.nn.Module:
    torch.manual_seed(seed)
    layers: list[torch.nn.Module] = [torch.nn.Conv2d(3, 4, 3), torch.nn.ReLU()]
    if dropout is not None:
        layers.append(torch.nn.Dropout(dropout))
    layers += [torch.nn.Flatten(), torch.nn.Linear(4 * 6 * 6, 1), torch.nn.Flatten(0)]
    return torch.nn.Sequential(*layers).eval()


# ---------------------------------------------------------------- MC-dropout
def test_a_model_without_dropout_is_refused_naming_its_class() -> None:
    class NoDropoutADS(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.fc = torch.nn.Linear(3, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.fc(x)

    with pytest.raises(SignalError, match="NoDropoutADS has no dropout layer"):
        MCDropout(NoDropoutADS(), scale)
    with pytest.raises(SignalError, match="Sequential: every dropout layer has p = 0"):
        MCDropout(tiny(dropout=0.0), scale)
    with pytest.raises(SignalError, match="torch.nn.Module"):
        MCDropout(lambda x: x, scale)  # type: ignore[arg-type]
    for bad in ({"passes": 1}, {"seed": "a"}, {"statistic": "iqr"}, {"output_index": -1}):
        with pytest.raises(SignalError):
            MCDropout(tiny(), scale, **bad)


@given(seed=st.integers(0, 2**31 - 1), passes=st.integers(2, 16))
@settings(max_examples=15)
def test_mc_dropout_is_deterministic_under_its_seed(seed: int, passes: int) -> None:
    model = tiny()
    a = MCDropout(model, scale, passes=passes, seed=seed)
    b = MCDropout(copy.deepcopy(model), scale, passes=passes, seed=seed)
    first = [a.update(FRAME) for _ in range(3)]
    assert first == [b.update(FRAME) for _ in range(3)]
    a.reset()
    assert first == [a.update(FRAME) for _ in range(3)]  # reset restarts the mask stream
    assert all(s > 0 for s in first) and len(set(first)) == 3  # new masks every step


def test_mc_dropout_score_is_the_std_of_t_batched_passes_with_dropout_only_in_train_mode() -> None:
    model = tiny()
    model.train()  # the user's mode: restored after each step
    mc = MCDropout(model, scale, passes=10, seed=7)
    score = mc.update(FRAME)
    assert model.training and all(m.training for m in model.modules())
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(7)
        model.eval()
        model[2].train()
        with torch.no_grad():
            out = model(torch.from_numpy(scale(FRAME))[None].expand(10, 3, 8, 8).contiguous())
    # the conv before the dropout runs once on the frame (float32: batch 1 and batch 10 may
    # round the last bit differently)
    assert mc.shared_layers == 2
    assert score == pytest.approx(float(out.double().std(unbiased=False)), rel=1e-5)
    assert mc.prediction == pytest.approx(float(out.mean()), rel=1e-5)
    var = MCDropout(model, scale, passes=10, seed=7, statistic="var").update(FRAME)
    assert var == pytest.approx(score**2, rel=1e-9)


def test_sharing_the_layers_before_the_dropout_gives_the_scores_of_t_whole_passes() -> None:
    """DAVE-2's convolutions all come before its dropout: they run once per frame, and the
    score is that of T full passes with the same masks."""
    from deepguard.testbed.models import preprocess
    from deepguard.testbed.networks import build_model

    class Wrapped(torch.nn.Module):  # not a Sequential: the whole model runs on the T copies
        def __init__(self, inner: torch.nn.Module) -> None:
            super().__init__()
            self.inner = inner

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.inner(x)

    model = build_model("dave2").eval()
    frame = np.random.default_rng(3).integers(0, 255, (96, 96, 3), dtype=np.uint8)
    shared = MCDropout(model, preprocess, passes=8, seed=5)
    whole = MCDropout(Wrapped(model), preprocess, passes=8, seed=5)
    assert (shared.shared_layers, whole.shared_layers) == (10, 0)  # five conv + ELU pairs
    for _ in range(3):
        assert shared.update(frame) == pytest.approx(whole.update(frame), rel=1e-5)


def test_mc_dropout_keeps_batch_norm_in_eval_mode() -> None:
    model = torch.nn.Sequential(
        torch.nn.Conv2d(3, 4, 3),
        torch.nn.BatchNorm2d(4),
        torch.nn.Dropout(0.3),
        torch.nn.Flatten(),
        torch.nn.Linear(4 * 6 * 6, 1),
    )
    model.train()
    before = model[1].running_mean.clone()
    MCDropout(model, scale, passes=5).update(FRAME)
    assert torch.equal(model[1].running_mean, before)  # batch statistics neither used nor learnt
    assert model[1].training


def test_mc_dropout_leaves_the_global_rng_alone() -> None:
    mc = MCDropout(tiny(), scale, passes=4)
    torch.manual_seed(123)
    expected = torch.rand(3)
    torch.manual_seed(123)
    mc.update(FRAME)
    assert torch.equal(torch.rand(3), expected)


def test_the_testbed_ads_models_have_dropout_and_give_a_spread() -> None:
    from deepguard.testbed.models import preprocess
    from deepguard.testbed.names import MODEL_NAMES
    from deepguard.testbed.networks import build_model

    frame = np.random.default_rng(1).integers(0, 255, (96, 96, 3), dtype=np.uint8)
    for name in MODEL_NAMES:
        torch.manual_seed(0)
        model = build_model(name).eval()
        pre = (lambda f: preprocess(f)[None]) if name == "chauffeur" else preprocess
        score = MCDropout(model, pre, passes=4).update(frame)
        assert math.isfinite(score) and score > 0, name


# ---------------------------------------------------------------- ensemble
def test_ensemble_of_copies_has_zero_spread_and_of_seeds_a_positive_one() -> None:
    base = tiny(0, dropout=None)
    copies = DeepEnsemble([base, copy.deepcopy(base), copy.deepcopy(base)], scale)
    assert copies.update(FRAME) == 0.0
    seeds = DeepEnsemble([tiny(s, dropout=None) for s in range(4)], scale)
    score = seeds.update(FRAME)
    with torch.no_grad():
        outs = torch.stack([m(torch.from_numpy(scale(FRAME))[None])[0] for m in seeds.models])
    assert score == pytest.approx(float(outs.double().std(unbiased=False)), rel=1e-9)


def test_ensemble_members_keep_their_mode_and_are_scored_in_eval_mode() -> None:
    members = [tiny(s) for s in range(2)]  # with dropout: eval mode makes them deterministic
    for m in members:
        m.train()
    ens = DeepEnsemble(members, scale)
    assert ens.update(FRAME) == ens.update(FRAME)
    assert all(m.training for m in members)


def test_ensemble_refusals() -> None:
    with pytest.raises(SignalError, match="at least 2"):
        DeepEnsemble([tiny()], scale)
    with pytest.raises(SignalError, match="2 models but 1 weights"):
        DeepEnsemble([tiny(), tiny(1)], scale, weights=["a.pt"])


# ---------------------------------------------------------------- faults
@pytest.mark.parametrize(
    "frame",
    [
        np.full((8, 8, 3), np.nan, np.float32),
        np.zeros((5, 5, 3), np.uint8),  # the model cannot take it
        np.zeros((8, 8), np.uint8),  # preprocess cannot take it
        None,
        "frame",
    ],
    ids=["nan", "shape", "channels", "none", "str"],
)
def test_bad_frames_are_fault_verdicts(frame: object) -> None:
    for stage in (MCDropout(tiny(), scale, passes=3), DeepEnsemble([tiny(), tiny(1)], scale)):
        mon = SignalMonitor(stage, BANDS, name="uncertainty")
        assert not mon.step(FRAME).fault
        verdict = mon.step(frame)
        assert verdict.fault and math.isnan(verdict.score) and "uncertainty" in verdict.reason


def test_a_model_with_non_finite_output_is_a_fault() -> None:
    model = tiny()
    with torch.no_grad():
        model[4].bias.fill_(math.inf)
    verdict = SignalMonitor(MCDropout(model, scale, passes=3), BANDS).step(FRAME)
    assert verdict.fault and "not finite" in verdict.reason


# ---------------------------------------------------------------- persistence
def test_mc_dropout_save_load_round_trip(tmp_path) -> None:
    model = tiny()
    weights = tmp_path / "ads.pt"
    torch.save({"name": "tiny", "state_dict": model.state_dict()}, weights)  # testbed format
    mon = SignalMonitor(MCDropout(model, scale, passes=6, seed=3, weights=weights), BANDS)
    before = mon.score_batch([FRAME] * 5).scores
    folder = mon.save(tmp_path / "unc")
    loaded = SignalMonitor.load(folder, model=tiny(seed=9), preprocess=scale)
    assert loaded.score_batch([FRAME] * 5).scores.tolist() == before.tolist()
    text = (folder / "signal.json").read_text()
    assert str(weights.resolve()) in text and "state_dict" not in text  # path + sha256 only
    with pytest.raises(ArtifactError, match="preprocess"):
        SignalMonitor.load(folder, model=tiny(), preprocess=other_scale)
    torch.save(tiny(seed=5).state_dict(), weights)  # the file changed after saving
    with pytest.raises(ArtifactError, match="sha256"):
        SignalMonitor.load(folder, model=tiny(), preprocess=scale)


def test_save_needs_the_weights_file_of_the_current_weights(tmp_path) -> None:
    with pytest.raises(SignalError, match="give weights="):
        SignalMonitor(MCDropout(tiny(), scale)).save(tmp_path / "a")
    other = tmp_path / "other.pt"
    torch.save(tiny(seed=4).state_dict(), other)
    with pytest.raises(SignalError, match="does not hold the current weights"):
        SignalMonitor(MCDropout(tiny(), scale, weights=other)).save(tmp_path / "b")


def test_ensemble_save_load_round_trip(tmp_path) -> None:
    models, paths = [tiny(s, dropout=None) for s in range(3)], []
    for i, m in enumerate(models):
        paths.append(tmp_path / f"m{i}.pt")
        torch.save(m.state_dict(), paths[-1])
    mon = SignalMonitor(DeepEnsemble(models, scale, weights=paths), BANDS, name="ens")
    folder = mon.save(tmp_path / "ens")
    fresh = [tiny(10 + s, dropout=None) for s in range(3)]
    loaded = SignalMonitor.load(folder, models=fresh, preprocess=scale)
    assert loaded.step(FRAME) == mon.step(FRAME) and loaded.name == "ens"
    with pytest.raises(ArtifactError, match="3 weights files, given 2"):
        SignalMonitor.load(folder, models=fresh, preprocess=scale, weights=paths[:2])


def test_docstring_examples() -> None:
    import deepguard.monitors.uncertainty as module

    assert doctest.testmod(module, optionflags=doctest.ELLIPSIS).failed == 0
