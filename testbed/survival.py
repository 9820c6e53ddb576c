"""Survival-aware scoring of a campaign's unguarded runs: every single testbed signal and every
guard, scored offline on the same recorded runs as the paper's approaches, so that the
survival-aware table (``results.json`` rows ``survival``) sets them side by side.

* a **single signal** (``cte``, ``tlc``, ``uncertainty``, ...) is scored from the run's log (the
  vehicle readings the guard saw, :func:`~.guards.signal_inputs`: for ``reference`` the map
  readings of the run replayed on its track) or frames, and alarms at its
  θ(FAR ``threshold_far``), calibrated on the ADS's nominal drives (never on an anomaly);
* a **guard** is replayed open loop: its enforcer is stepped along the unguarded run with the
  signals' per-step scores, and its per-step *level* is the score; it alarms at its stop level
  (emergency brake or hand-over), the decision that matters for needless stops.

>>> import numpy as np
>>> from deepguard.testbed.guards import load_guard
>>> from deepguard.testbed.guard_builder import GuardMonitors, build_guard
>>> plan = load_guard("deepguard")
>>> class Camera:  # a stand-in for the detector's monitor, banded by the spec
...     bands = plan.spec.signals["novelty"].resolve()
>>> enforcer = build_guard(plan, GuardMonitors(Camera(), rebanded=False)).enforcer
>>> log = {"steering": np.zeros(3), "throttle": np.full(3, .5), "brake": np.zeros(3),
...        "speed": np.full(3, 10.0)}
>>> replay_levels(plan, enforcer, {"novelty": np.array([0.0, 0.5, 0.5])}, log).tolist()
[0.0, 3.0, 3.0]
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .guards import (
    VEHICLE_STAGES,
    GuardPlan,
    calibrate_signal_monitor,
    guard_view,
    restarted_before,
    signal_inputs,
    signal_scores,
    stage_and_inputs,
)

if TYPE_CHECKING:
    from .runs import RecordedRun


def alone_monitors(
    names: tuple[str, ...],
    far: float,
    nominal_logs: list[Mapping[str, np.ndarray]],
    nominal_frames: list[np.ndarray],
    driver: Any,
) -> dict[str, Any]:
    """Each signal of ``names`` as a one-cut monitor at θ(``far``), calibrated on the ADS's
    nominal drives: what the survival table scores each signal alone with."""
    import warnings

    from deepguard.specs import CalibrationError, DeepGuardWarning, Signal

    one_cut = Signal(scale="far", cuts={"B1": far})
    monitors = {}
    for name in names:
        stage, inputs = stage_and_inputs(name, nominal_logs, nominal_frames, driver)
        try:
            monitors[name] = calibrate_signal_monitor(name, stage, inputs, one_cut)
        except CalibrationError as exc:  # e.g. a constant signal: it cannot be scored alone
            message = f"signal {name} left out of the survival table: {exc}"
            warnings.warn(message, DeepGuardWarning, stacklevel=2)
    return monitors


def replay_levels(
    plan: GuardPlan,
    enforcer: Any,
    scores: Mapping[str, np.ndarray],
    log: Mapping[str, np.ndarray],
) -> np.ndarray:
    """The level ``plan``'s ``enforcer`` (reset first; banded as in the guarded runs, e.g.
    :func:`~.guard_builder.build_guard`) takes at every step of a recorded (unguarded) run, stepped
    open loop with the signals' per-step ``scores`` (``novelty`` alone for the paper's guard), the
    run's commands and the speed the frame was taken at. A NaN score is a fault (fail-safe).
    Each restart of the unguarded run (the car put back on the centreline after a
    misbehaviour) starts a new episode: the enforcer is reset, as the hand-over and the
    re-engagement leave it in closed loop, so that a stop latched at one misbehaviour does not
    count as the prediction of the next."""
    enforcer.reset()
    names = plan.spec.signal_names
    columns = [np.asarray(scores[n], dtype=np.float64) for n in names]
    steer, throttle, brake = (
        np.asarray(log[c], dtype=np.float64) for c in ("steering", "throttle", "brake")
    )
    speed = guard_view(log, "speed")
    restarted = restarted_before(log)
    levels = np.zeros(len(steer), dtype=np.float64)
    for i in range(len(steer)):
        if i < len(restarted) and restarted[i]:
            enforcer.reset()
        values = [float(c[i]) for c in columns]
        verdict: Any = dict(zip(names, values))
        command = (float(steer[i]), float(throttle[i]), float(brake[i]))
        levels[i] = enforcer.step(verdict, command, float(speed[i])).level
    return levels


def score_signals(
    store: Any,
    ads: str,
    runs: Sequence[RecordedRun],
    logs: Mapping[str, Mapping[str, np.ndarray]],
    monitors: Mapping[str, Any],
) -> dict[str, dict[str, np.ndarray]]:
    """Each signal monitor's per-step scores along each recorded run, by signal then cell key;
    frame signals are scored on the run's recorded frames and cached as error cells."""
    from .runs import errors_cell

    scores: dict[str, dict[str, np.ndarray]] = {}
    for name, mon in monitors.items():
        if name in VEHICLE_STAGES:
            inputs = {r.key: signal_inputs(name, logs[r.key]) for r in runs}  # map: replayed
            scores[name] = {key: signal_scores(mon, seen) for key, seen in inputs.items()}
            continue

        def scorer(frames: Any, mon: Any = mon) -> np.ndarray:
            return signal_scores(mon, list(frames))

        scores[name] = {
            r.key: errors_cell(store, f"errors/{ads}/{name}/{r.key}", r, scorer) for r in runs
        }
    return scores


def replay_runs(
    plan: GuardPlan,
    enforcer: Any,
    runs: Sequence[RecordedRun],
    logs: Mapping[str, Mapping[str, np.ndarray]],
    scores: Mapping[str, Mapping[str, np.ndarray]],
) -> dict[str, np.ndarray]:
    """:func:`replay_levels` along each run (``scores``: by signal, then cell key)."""
    names = plan.spec.signal_names
    return {
        r.key: replay_levels(plan, enforcer, {n: scores[n][r.key] for n in names}, logs[r.key])
        for r in runs
    }
