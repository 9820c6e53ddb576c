"""The highway campaign file: ``environment: highway`` and what is trained, calibrated and
driven (a frozen pydantic model; ``deepguard evaluate --campaign FILE`` reads it when the
YAML's ``environment`` key says ``highway``).

>>> cfg = HighwayCampaign(environment="highway", name="mini",
...                       anomalies=[{"kind": "fog"}, {"kind": "brakecheck", "intensity": 0.5}])
>>> [a.label for a in cfg.anomalies], cfg.protocol.fps
(['fog@1', 'brakecheck@0.5'], 5.0)
>>> len(cfg.runs)  # (nominal + 2 anomalies) x 5 test seeds
15
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from deepguard.testbed.anomalies import Ramp
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.metrics import WindowProtocol

from .anomalies import AnomalySpec
from .env import HighwayConfig

__all__ = ["DEFAULT_GUARDS", "HighwayCampaign", "load_highway_campaign"]

#: The guards a highway campaign evaluates by default: the traffic guard and the paper's.
DEFAULT_GUARDS = ("examples/specs/highway-traffic.yaml", "examples/specs/highway-paper.yaml")


class HighwayCampaign(BaseModel):
    """A highway campaign (docs/highway.md §5): training and calibration seeds (never tested
    on), unseen test seeds, anomalies ramped by ``ramp``, the guards (spec paths)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    environment: Literal["highway"]
    name: str = Field("highway", pattern=r"^[A-Za-z0-9_.-]+$")
    train_seeds: tuple[int, ...] = tuple(range(1, 17))
    collect_steps: int = Field(150, ge=10)
    ads_epochs: int = Field(15, ge=1)
    detector: Literal["vae", "dae", "sae", "denoising"] = "vae"
    detector_epochs: int = Field(10, ge=1)
    calibration_seeds: tuple[int, ...] = (500, 501, 502, 503)
    test_seeds: tuple[int, ...] = (1000, 1001, 1002, 1003, 1004)
    steps: int = Field(150, ge=20)
    anomalies: tuple[AnomalySpec, ...] = (AnomalySpec(kind="fog"), AnomalySpec(kind="brakecheck"))
    ramp: Ramp = Ramp(start=20, duration=40)
    guards: tuple[str, ...] = DEFAULT_GUARDS
    threshold_far: float = Field(0.05, gt=0, lt=1)
    ar_horizon: int = Field(1, ge=1)
    selforacle_window: int = Field(5, ge=1)
    protocol: WindowProtocol = WindowProtocol(
        fps=5.0, reaction_seconds=0.4, anomaly_seconds=2.0, normal_seconds=2.0
    )
    env: HighwayConfig = HighwayConfig()
    #: Steps of each of the interleaved unguarded / guarded runs the loop ratio is timed on.
    loop_ratio_steps: int = Field(150, ge=10)
    loop_ratio_pairs: int = Field(5, ge=1)

    @model_validator(mode="after")
    def _unseen(self) -> HighwayCampaign:
        seen = set(self.train_seeds) | set(self.calibration_seeds)
        overlap = sorted(seen & set(self.test_seeds))
        if overlap:
            raise ValueError(f"test seeds {overlap} are also training or calibration seeds")
        if self.protocol.fps != self.env.policy_hz:
            raise ValueError(
                f"protocol.fps {self.protocol.fps:g} must be the policy rate {self.env.policy_hz}"
            )
        return self

    @property
    def runs(self) -> list[tuple[AnomalySpec | None, int]]:
        """Every (anomaly or None, test seed) of the campaign: nominal runs first."""
        settings: list[AnomalySpec | None] = [None, *self.anomalies]
        return [(s, seed) for s in settings for seed in self.test_seeds]

    @property
    def artifact_tag(self) -> str:
        """The cache folder name of the trained artifacts (what they were made from)."""
        seeds = f"{self.train_seeds[0]}-{self.train_seeds[-1]}x{len(self.train_seeds)}"
        return f"s{seeds}-n{self.collect_steps}-e{self.ads_epochs}"


def load_highway_campaign(path: str | os.PathLike[str]) -> HighwayCampaign:
    """Read and validate a highway campaign YAML (one :class:`TestbedError` line per problem).

    >>> load_highway_campaign("/nonexistent.yaml")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    deepguard.testbed.errors.TestbedError: cannot read campaign /nonexistent.yaml: ...
    """
    import yaml

    try:
        raw = yaml.safe_load(Path(path).read_text(encoding="utf-8"))
    except (OSError, yaml.YAMLError) as exc:
        raise TestbedError(f"cannot read campaign {path}: {exc}") from None
    try:
        return HighwayCampaign.model_validate(raw)
    except ValidationError as exc:
        lines = [
            f"{path}: {'.'.join(str(p) for p in e['loc']) or '<top>'}: {e['msg']}"
            for e in exc.errors()
        ]
        raise TestbedError("\n".join(lines)) from None
