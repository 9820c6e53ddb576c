"""Nominal data collection with the expert (steering noise injected and corrected).

Datasets live in the cache (default ``runs/cache``) as ``nominal-<tag>.npz`` with ``frames``
(N×96×96×3 uint8), ``steering`` (the expert's clean label), ``executed`` (what was applied),
``speed``, ``cte``, ``track`` (seed) and ``step`` (frame id), one record every ``every`` frames.

>>> cfg = CollectConfig(seeds=(7,), steps=80, every=4)
>>> data = collect(cfg, save=False, progress=False)
>>> data["frames"].shape[1:], len(data["frames"]) == len(data["steering"])
((96, 96, 3), True)
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .errors import ArtifactMissing, TestbedError
from .expert import Expert, ExpertConfig, SteeringNoise
from .sim import ZOOM_FRAMES, CarRacingSim

#: Seeds of the tracks used for training data; evaluation uses seeds ≥ 1000 (unseen tracks).
TRAIN_SEEDS: tuple[int, ...] = tuple(range(1, 13))
#: First seed of the unseen evaluation tracks.
EVAL_SEED0 = 1000


def cache_dir(path: str | os.PathLike[str] | None = None) -> Path:
    """The artifact cache (created): ``path``, else ``$DEEPGUARD_CACHE``, else ``runs/cache``;
    :class:`~.errors.TestbedError` when it cannot be created.

    >>> cache_dir("/tmp/x").name
    'x'
    """
    p = Path(path or os.environ.get("DEEPGUARD_CACHE", "runs/cache"))
    try:
        p.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise TestbedError(f"cannot use {p} as the artifact cache: {exc.strerror or exc}") from None
    return p


class CollectConfig(BaseModel):
    """What to record: tracks, steps per track, sampling, noise."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    seeds: tuple[int, ...] = TRAIN_SEEDS
    steps: int = Field(1300, ge=1, description="control steps per track (after the zoom-in)")
    every: int = Field(2, ge=1, description="record one frame every this many steps")
    noise_sigma: float = Field(0.35, ge=0)
    noise_duty: float = Field(0.4, ge=0, le=1)
    expert: ExpertConfig = ExpertConfig()
    tag: str = "default"


def collect(
    config: CollectConfig | None = None,
    cache: str | os.PathLike[str] | None = None,
    save: bool = True,
    progress: bool = True,
) -> dict[str, np.ndarray]:
    """Drive the expert on ``config.seeds`` and return (and by default save) the dataset."""
    from tqdm import tqdm

    cfg = config or CollectConfig()
    expert = Expert(cfg.expert)
    out: dict[str, list] = {
        k: [] for k in ("frames", "steering", "executed", "speed", "cte", "track", "step")
    }
    bar = tqdm(
        total=len(cfg.seeds) * (cfg.steps + ZOOM_FRAMES), desc="collect", disable=not progress
    )
    for seed in cfg.seeds:
        sim = CarRacingSim(seed=seed)
        frame = sim.reset()
        noise = SteeringNoise(seed=seed, sigma=cfg.noise_sigma, duty=cfg.noise_duty)
        for step in range(cfg.steps + ZOOM_FRAMES):
            cmd = expert.act(sim)
            st = sim.state()
            if step >= ZOOM_FRAMES and step % cfg.every == 0:
                out["frames"].append(frame)
                out["steering"].append(cmd[0])
                out["speed"].append(st.speed)
                out["cte"].append(st.cte)
                out["track"].append(seed)
                out["step"].append(sim.frame_id)
            applied = cmd.copy()
            if step >= ZOOM_FRAMES:
                applied[0] = float(np.clip(cmd[0] + noise.sample(), -1, 1))
            if step >= ZOOM_FRAMES and step % cfg.every == 0:
                out["executed"].append(applied[0])
            frame = sim.step(applied)
            if sim.state().wheels_on_road == 0:
                frame = sim.restart()
            bar.update()
        sim.close()
    bar.close()
    data = {
        "frames": np.asarray(out["frames"], dtype=np.uint8),
        "steering": np.asarray(out["steering"], dtype=np.float32),
        "executed": np.asarray(out["executed"], dtype=np.float32),
        "speed": np.asarray(out["speed"], dtype=np.float32),
        "cte": np.asarray(out["cte"], dtype=np.float32),
        "track": np.asarray(out["track"], dtype=np.int32),
        "step": np.asarray(out["step"], dtype=np.int32),
    }
    if save:
        np.savez_compressed(dataset_path(cfg.tag, cache), **data)
    return data


def dataset_path(tag: str = "default", cache: str | os.PathLike[str] | None = None) -> Path:
    """Where the dataset ``tag`` lives in the cache."""
    return cache_dir(cache) / f"nominal-{tag}.npz"


def load_dataset(
    tag: str = "default", cache: str | os.PathLike[str] | None = None
) -> dict[str, np.ndarray]:
    """Load a dataset written by :func:`collect` (raises :class:`ArtifactMissing`)."""
    path = dataset_path(tag, cache)
    if not path.exists():
        raise ArtifactMissing(f"no dataset at {path}: run `deepguard collect` first")
    with np.load(path) as z:
        return {k: z[k] for k in z.files}
