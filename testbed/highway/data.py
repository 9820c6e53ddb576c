"""Nominal expert drives on the motorway: the behaviour-cloning data of the highway ADS and the
frames its camera monitors are trained on.

The expert (:class:`~deepguard.testbed.highway.expert.LaneKeepingACC`) labels every frame; the
car executes the label plus a small AR(1) perturbation (DART-style noise injection), so the
data shows how to recover from the drifts the cloned ADS will make, not only the expert's own
perfect states. A collision ends a drive (it is rare: the expert keeps 1.5 s of headway).

>>> data = collect_expert(seeds=(1,), steps=5)
>>> data["camera"].shape, data["radar"].shape, data["actions"].shape, data["seed"].tolist()
((5, 96, 96, 2), (5, 3), (5, 3), [1, 1, 1, 1, 1])
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .env import HighwayConfig, HighwayDrive
from .expert import LaneKeepingACC

__all__ = ["collect_expert", "load_data", "save_data"]


def collect_expert(
    seeds: Sequence[int],
    steps: int,
    env_config: HighwayConfig | None = None,
    *,
    steer_noise: float = 0.25,
    accel_noise: float = 0.15,
    progress: bool = False,
) -> dict[str, np.ndarray]:
    """Drive the expert ``steps`` steps on each of ``seeds``: observations (``camera``,
    ``radar``), expert
    labels ``actions`` (steer, throttle, brake), ``seed`` and ``step`` per frame."""
    env = HighwayDrive(env_config)
    expert = LaneKeepingACC(env=env.config)
    camera, radar, actions, seed_of, step_of = [], [], [], [], []
    for seed in seeds:
        obs, _ = env.reset(seed=int(seed))
        rng = np.random.default_rng([int(seed), 3])
        noise = np.zeros(2)
        for step in range(steps):
            label = expert.act(env.state())
            camera.append(obs["camera"])
            radar.append(obs["radar"])
            actions.append(label)
            seed_of.append(int(seed))
            step_of.append(step)
            noise = 0.8 * noise + rng.normal(0.0, [steer_noise, accel_noise]) * 0.6
            executed = label.copy()
            executed[0] = np.clip(executed[0] + noise[0], -1, 1)
            if noise[1] >= 0:
                executed[1] = np.clip(executed[1] + noise[1], 0, 1)
            else:
                executed[2] = np.clip(executed[2] - noise[1], 0, 1)
            obs, _, terminated, _, _ = env.step(executed)
            if terminated:
                break
        if progress:
            print(f"  expert seed {seed}: {step + 1} steps", flush=True)
    env.close()
    return {
        "camera": np.asarray(camera, dtype=np.uint8),
        "radar": np.asarray(radar, dtype=np.float32),
        "actions": np.asarray(actions, dtype=np.float64),
        "seed": np.asarray(seed_of, dtype=np.int64),
        "step": np.asarray(step_of, dtype=np.int64),
    }


def save_data(data: dict[str, np.ndarray], path: str | os.PathLike[str]) -> Path:
    """Write the drives to ``path`` (npz, written to a temporary name first)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(tmp, **data)
    tmp.replace(path)
    return path


def load_data(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """Read drives written by :func:`save_data`."""
    with np.load(Path(path)) as z:
        return {k: z[k] for k in z.files}
