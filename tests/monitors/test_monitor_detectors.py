"""The detector registry, the architecture classes and the numbers they train to."""

from __future__ import annotations

import argparse
import re
import typing
from pathlib import Path

import numpy as np
import pytest
from monitor_synth import PRE, road_frames
from pydantic import ValidationError

from deepguard.monitors import (
    DETECTORS,
    Detector,
    DetectorConfig,
    DetectorError,
    DetectorName,
    Preprocessing,
    detector_class,
    make_detector,
)
from deepguard.monitors.cli import register

MONITORS = Path(__file__).resolve().parents[2] / "monitors"


def test_names_are_declared_once_and_each_has_one_class() -> None:
    assert DETECTORS == typing.get_args(DetectorName)
    classes = [detector_class(name) for name in DETECTORS]
    assert len(set(classes)) == len(DETECTORS)
    for name, cls in zip(DETECTORS, classes):
        assert cls.name == name and issubclass(cls, Detector)
        assert type(make_detector(name)) is cls
        assert type(Detector(DetectorConfig(name=name), Preprocessing())) is cls
    with pytest.raises(DetectorError, match="unknown detector 'pca'"):
        detector_class("pca")
    with pytest.raises(ValidationError):
        DetectorConfig(name="pca")


def test_a_class_refuses_another_detectors_config() -> None:
    with pytest.raises(DetectorError, match="not 'vae'"):
        detector_class("sae")(DetectorConfig(name="vae"), Preprocessing())


def test_cli_offers_exactly_the_registered_detectors() -> None:
    parser = argparse.ArgumentParser()
    register(parser.add_subparsers(dest="command"))
    monitor = parser._subparsers._group_actions[0].choices["monitor"]  # type: ignore[union-attr]
    train = monitor._subparsers._group_actions[0].choices["train"]  # type: ignore[union-attr]
    (action,) = [a for a in train._actions if a.dest == "detector"]
    assert tuple(action.choices) == DETECTORS


def test_architectures_differ_by_hooks_not_by_name_switches() -> None:
    """No module compares the detector name; Monitor touches no private detector member."""
    switch = re.compile(r"\b(self|cfg|config|det|detector)(\.config)?\.name\s*(==|!=|in)\s*[\"'(]")
    for path in sorted(MONITORS.rglob("*.py")):
        assert not switch.search(path.read_text()), path
    assert not re.search(r"detector\._|det\._|\._net\b", (MONITORS / "monitor.py").read_text())


def test_architecture_option_defaults() -> None:
    assert make_detector("lstm").window == 5 and make_detector("sae", window=5).window == 1
    assert make_detector("vae").config.latent == 16
    assert make_detector("lstm", window=3).window == 3


# Train losses of the three epochs below, recorded with the implementation before the detectors
# were split into one class per architecture (same seeds, same generator draws): a change of the
# seeding or of the order of the random draws moves them by far more than the tolerance.
GOLDEN_LOSSES = {
    ("sae", False): (0.03285566717386246, 0.02204613108187914, 0.01497116032987833),
    ("dae", False): (0.03535533603280783, 0.03155537601560354, 0.02147177793085575),
    ("denoising", False): (0.035345825366675854, 0.031016190070658922, 0.020637236535549164),
    ("vae", False): (0.03573808679357171, 0.025026668328791857, 0.018971514888107777),
    ("cae", False): (0.0370723782107234, 0.03598627168685198, 0.0346261253580451),
    ("lstm", False): (0.035963731187005195, 0.03335339984586162, 0.028664994624353225),
    ("sae", True): (0.03130100779235363, 0.01853410080075264, 0.013209978491067887),
    ("lstm", True): (0.03566597459407953, 0.031819674162528455, 0.02535529912282259),
}


@pytest.mark.parametrize("name, crossfit", list(GOLDEN_LOSSES), ids=str)
def test_training_reproduces_the_recorded_losses(name: str, crossfit: bool) -> None:
    frames = road_frames(160, seed=0)
    groups = np.repeat([4, 9, 2, 7], 40) if crossfit else None
    det = make_detector(
        name, epochs=3, batch_size=32, val_fraction=0.2, patience=2, progress=False, **PRE
    )
    det.fit(frames, groups=groups)
    assert det.training_.train_losses == pytest.approx(GOLDEN_LOSSES[name, crossfit], rel=1e-4)
