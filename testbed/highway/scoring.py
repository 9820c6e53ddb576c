"""Offline scoring of the recorded unguarded highway runs: every approach's per-step scores
(the paper's DeepGuard, SelfOracle and DeepRoad on the camera frames; each signal alone) and
each guard's open-loop replay (the level its enforcer takes along the run, fed the signals'
scores, the ADS's commands and the speed), as the CarRacing campaign scores its runs.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec
>>> spec = load_spec("examples/specs/highway-paper.yaml")
>>> bands = spec.signals["novelty"].resolve({0.05: 0.1, 0.01: 0.2, 0.001: 0.3}.get)
>>> enforcer = Enforcer(compile_spec(spec), bands={"novelty": bands})
>>> novelty = np.array([0.0, 0.15, 0.25, 0.35])
>>> replay_levels(enforcer, {"novelty": novelty}, [np.zeros(3)] * 4, np.full(4, 20.0)).tolist()
[0.0, 1.0, 2.0, 3.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from .signals import VEHICLE_SIGNALS, current_frame

__all__ = ["camera_scores", "replay_levels", "signal_scores"]


def camera_scores(
    monitor: Any, validator: Any, observations: Sequence[Any], window: int
) -> dict[str, np.ndarray]:
    """DeepGuard's AR-filtered score, SelfOracle's window maximum of the raw errors and the
    DeepRoad distance of one run's camera frames."""
    from deepguard.monitors import WindowMax, filter_series

    frames = np.asarray([current_frame(o) for o in observations])
    batch = monitor.score_batch(frames)
    out = {
        "DeepGuard": np.asarray(batch.scores, float),
        "SelfOracle": filter_series(WindowMax(window), batch.errors),
    }
    if validator is not None:
        out["DeepRoad"] = np.asarray(validator.decision_function(np.repeat(frames, 3, -1)))
    return out


def signal_scores(
    monitor: Any, name: str, observations: Sequence[Any], readings: Sequence[Any]
) -> np.ndarray:
    """The scores of signal ``name``'s ``monitor`` along one run (NaN where it faults): a
    vehicle signal on the readings, the others on the observations."""
    inputs = readings if name in VEHICLE_SIGNALS else observations
    return np.asarray(monitor.score_batch(list(inputs)).scores)


def replay_levels(
    enforcer: Any,
    scores: Mapping[str, np.ndarray],
    commands: Sequence[np.ndarray],
    speed: np.ndarray,
) -> np.ndarray:
    """The level ``enforcer`` (reset first) takes at each step of a recorded run, stepped open
    loop with the signals' ``scores`` (a NaN score is a fault: the fail-safe)."""
    enforcer.reset()
    levels = np.zeros(len(commands), dtype=np.float64)
    for i, command in enumerate(commands):
        verdicts = {name: float(values[i]) for name, values in scores.items()}
        triple = (float(command[0]), float(command[1]), float(command[2]))
        levels[i] = enforcer.step(verdicts, triple, float(speed[i])).level
    return levels
