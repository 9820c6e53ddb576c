"""Fixtures for the monitor tests: few torch threads, nominal frames, small trained detectors."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from monitor_synth import PRE, road_frames


@pytest.fixture(autouse=True, scope="session")
def _few_threads() -> None:
    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def nominal() -> np.ndarray:
    return road_frames(360, seed=0)


@pytest.fixture(scope="session")
def trained(nominal: np.ndarray) -> dict:
    """One small trained detector per name (few epochs), shared across tests."""
    from deepguard.monitors import DETECTORS, make_detector

    out = {}
    for name in DETECTORS:
        det = make_detector(
            name, epochs=8, batch_size=32, val_fraction=0.2, patience=3, progress=False, **PRE
        )
        out[name] = det.fit(nominal)
    return out
