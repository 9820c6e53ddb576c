"""One calibration policy (issue 9 §3): the campaign's monitor and the one `deepguard monitor
train` / `Monitor.from_detector` build from the same detector and data get the same θ."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from deepguard.monitors import Monitor, make_detector
from deepguard.specs import load_spec, shipped_spec_path
from deepguard.testbed.artifacts import ensure_monitor
from deepguard.testbed.config import CampaignConfig


def _nominal_tracks() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(3)
    base = rng.integers(60, 140, (1, 96, 96, 3))
    frames = np.clip(base + rng.normal(0, 12, (120, 96, 96, 3)), 0, 255).astype(np.uint8)
    return {"frames": frames, "track": np.repeat([1, 2, 3], 40)}


def test_campaign_monitor_has_the_theta_of_the_cli_policy(tmp_path: Path) -> None:
    data = _nominal_tracks()
    cfg = CampaignConfig(
        detectors=("sae",), train_tracks=(1, 2, 3), detector_epochs=1, ar_horizon=3
    )
    campaign = ensure_monitor("sae", data, cfg, tmp_path, progress=False)
    # the same detector trained again on the same data, calibrated through the public policy
    det = make_detector("sae", epochs=1, far=cfg.threshold_far, progress=False)
    threads = torch.get_num_threads()
    torch.set_num_threads(2)  # as the campaign trains (float sums depend on the thread count)
    try:
        det.fit(data["frames"], groups=data["track"])
    finally:
        torch.set_num_threads(threads)
    spec = load_spec(shipped_spec_path(cfg.spec))
    api = Monitor.from_detector(det, spec, horizon=cfg.ar_horizon, mode=cfg.ar_mode)
    assert campaign.calibration == api.calibration
    assert campaign.bands.cuts == api.bands.cuts
    theta = api.calibration.threshold(cfg.threshold_far)
    assert campaign.bands.cuts[0] == theta
    # and the cached copy a second campaign loads carries the same θ
    again = ensure_monitor("sae", data, cfg, tmp_path, progress=False)
    assert again.bands.cuts == campaign.bands.cuts
