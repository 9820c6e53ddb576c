"""The guards a campaign evaluates, named by spec: a shipped spec's name or any YAML file (v1 or
v2), and the testbed signals a v2 spec's signals are read from.

A v2 spec names its signals; in the testbed each name is one of :data:`TESTBED_SIGNALS`:

* ``novelty`` — the campaign detector's DeepGuard score (the AR-filtered reconstruction error of
  the camera frame; FAR cut points resolved by the monitor's own Gamma calibration);
* ``uncertainty`` — the ADS's MC-dropout steering spread (:class:`~deepguard.monitors.uncertainty
  .MCDropout`, ``UNCERTAINTY_PASSES`` passes);
* ``cte``, ``drift_rate``, ``tlc``, ``heading``, ``oscillation`` — the vehicle-state stages of
  :mod:`deepguard.monitors.vehicle` (cross-track error, its rate, time to line crossing, heading
  error, steering oscillation), read each step from the simulator's localization and odometry
  exactly as a user's vehicle would feed them (``docs/signals.md``);
* ``reference`` — the ADS's steering against a pure-pursuit reference on the lane-level map and
  the localization pose (:class:`~deepguard.monitors.reference.ReferenceDisagreement`), and
  ``risk`` — the learned risk signal over recent windows of the vehicle signals and
  ``reference`` (:class:`~deepguard.monitors.risk.RiskSignal`; its model is trained by
  :func:`~.risk_training.train_risk_models`). Both read a map reading
  (:mod:`.reference_readings`).

Every signal other than ``novelty`` is calibrated on the ADS's *own* nominal driving: unguarded
nominal runs on the campaign's ``calibration_tracks`` (unseen by the ADS, disjoint from the test
tracks). No anomaly is seen by any calibration, so every band is chosen without the anomaly it
is scored on (the campaign's leave-one-anomaly-out rule holds by construction).

>>> plan = load_guard("deepguard-calibrated")
>>> plan.name, plan.spec.signal_names, plan.frame_signals, plan.vehicle_signals
('deepguard-calibrated', ('novelty',), ('novelty',), ())
"""

from __future__ import annotations

import copy
import functools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .errors import TestbedError
from .reference_readings import (  # noqa: F401 - re-exported: the readings of recorded runs
    guard_view,
    readings_of,
    restarted_before,
    signal_inputs,
)

#: Testbed signal name -> what it is (the names a v2 spec evaluated here may use).
TESTBED_SIGNALS: dict[str, str] = {
    "novelty": "the detector's AR-filtered reconstruction error of the camera frame",
    "uncertainty": "MC-dropout steering spread of the ADS",
    "cte": "|cross-track error| (m)",
    "drift_rate": "lateral drift rate away from the centreline (m/s)",
    "tlc": "time-to-line-crossing urgency (1/s)",
    "heading": "|heading error| (rad)",
    "oscillation": "steering oscillation (sign changes of the steering command)",
    "reference": "|ADS steering - pure-pursuit reference on the map| (command units)",
    "risk": "learned probability of a misbehaviour within h steps (0..1)",
}

#: The signals read from the step's vehicle reading and their stage classes (in
#: :mod:`deepguard.monitors.vehicle`, else ``module:Class`` of :mod:`deepguard.monitors`).
VEHICLE_STAGES: dict[str, str] = {
    "cte": "CrossTrackError",
    "drift_rate": "DriftRate",
    "tlc": "TimeToLineCrossing",
    "heading": "HeadingError",
    "oscillation": "SteeringOscillation",
    "reference": "reference:ReferenceDisagreement",
    "risk": "risk:RiskSignal",
}

#: The signals computed from the camera frame.
FRAME_SIGNALS = ("novelty", "uncertainty")

#: The actions that stop the car: a level with one of them is a guard *stop*.
STOPPING_ACTIONS = frozenset({"emergency_brake", "safe_disengagement"})

#: MC-dropout passes of the ``uncertainty`` signal.
UNCERTAINTY_PASSES = 8


@dataclass(frozen=True, eq=False)
class GuardPlan:
    """One guard of a campaign: its spec, compiled automaton and the testbed signals it reads.
    Built once (:func:`load_guard`) and handed as it is (pickled) to the campaign's workers;
    two plans are equal when their names, spec contents and automata are
    (:attr:`fingerprint`)."""

    name: str
    source: str
    spec: Any
    automaton: Any
    frame_signals: tuple[str, ...]
    vehicle_signals: tuple[str, ...]

    @property
    def latched_states(self) -> tuple[str, ...]:
        """States left only by a human event: every level declared ``latched`` (a v1 level
        without self-healing), the top level's and DISENGAGED."""
        levels = self.spec.levels
        names = [lv.name for lv in levels[:-1] if lv.latched]
        return (*names, levels[-1].name, "DISENGAGED")

    @property
    def recover_after(self) -> int:
        """The longest calm stretch any recovering level waits before it is left."""
        timing = self.spec.timing.recover_after
        own = [lv.recover_after for lv in self.spec.levels if lv.recover_after is not None]
        return int(max([timing, *own]))

    @functools.cached_property
    def fingerprint(self) -> str:
        """sha256 (16 hex digits) of the spec's content and of the automaton: what a guarded
        cell was driven with (editing a FAR cut changes the first, not the second)."""
        import hashlib

        body = self.spec.model_dump_json() + self.automaton.sha256()
        return hashlib.sha256(body.encode()).hexdigest()[:16]

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GuardPlan):
            return NotImplemented
        return (self.name, self.fingerprint) == (other.name, other.fingerprint)

    def __hash__(self) -> int:
        return hash((self.name, self.fingerprint))

    @property
    def unproved(self) -> str:
        """Why the guard is not proved (``""``: it is; a plan is unproved only when loaded
        with ``allow_unproved``)."""
        proved, why = self.automaton.proof_status()
        return "" if proved else why

    @property
    def stop_level(self) -> int:
        """The lowest level whose actions stop the car (emergency brake or hand-over): a guard
        *stop* is a decision at or above it."""
        levels = self.spec.levels
        for i, level in enumerate(levels, start=1):
            if set(level.actions) & STOPPING_ACTIONS:
                return i
        return len(levels) + 1


def guard_source(ref: str) -> Path:
    """The spec file of a campaign guard: a shipped spec's name or a YAML path.

    >>> guard_source("deepguard").name
    'deepguard.yaml'
    """
    from deepguard.specs import SHIPPED_SPECS, shipped_spec_path

    if ref in SHIPPED_SPECS:
        return shipped_spec_path(ref)
    path = Path(ref)
    if not path.is_file():
        raise TestbedError(
            f"guard {ref!r}: no such spec file, and not a shipped spec ({', '.join(SHIPPED_SPECS)})"
        )
    return path


#: proof stamps by automaton sha256: a guard loaded again (tests, sweeps) is not re-proved
_STAMPS: dict[str, Any] = {}


def proved_automaton(spec: Any, *, allow_unproved: bool = False) -> Any:
    """``spec`` compiled and stamped by :func:`deepguard.proofs.prove` (a
    :class:`~deepguard.proofs.ProofError` naming the first violated property, unless
    ``allow_unproved``); the proof of an automaton already proved in this process is reused.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> proved_automaton(load_spec(shipped_spec_path())).proof_status()
    (True, '')
    """
    from dataclasses import replace

    from deepguard.enforcer import compile_spec
    from deepguard.proofs import prove

    automaton = compile_spec(spec)
    stamp = _STAMPS.get(automaton.sha256())
    if stamp is None or (not stamp.proved and not allow_unproved):
        stamp = prove(automaton, allow_unproved=allow_unproved).proof
        _STAMPS[automaton.sha256()] = stamp
    return replace(automaton, proof=stamp)


def load_guard(ref: str, *, allow_unproved: bool = False) -> GuardPlan:
    """Load, compile, prove and check the signals of one campaign guard
    (:class:`TestbedError` for a signal the testbed cannot provide; a
    :class:`~deepguard.specs.SpecError` for a bad spec; a
    :class:`~deepguard.proofs.ProofError` for a spec that does not prove, unless
    ``allow_unproved``: then :attr:`GuardPlan.unproved` says why)."""
    from deepguard.specs import load_spec

    path = guard_source(ref)
    spec = load_spec(path)
    signals = spec.signal_names
    unknown = [s for s in signals if s not in TESTBED_SIGNALS]
    if unknown:
        known = ", ".join(f"{k} ({v})" for k, v in TESTBED_SIGNALS.items())
        raise TestbedError(
            f"guard {spec.name!r} ({path}): unknown signal(s) {unknown}; the "
            f"testbed provides: {known}"
        )
    return GuardPlan(
        name=spec.name,
        source=str(path),
        spec=spec,
        automaton=proved_automaton(spec, allow_unproved=allow_unproved),
        frame_signals=tuple(s for s in signals if s in FRAME_SIGNALS),
        vehicle_signals=tuple(s for s in signals if s in VEHICLE_STAGES),
    )


def load_guards(refs: Sequence[str], *, allow_unproved: bool = False) -> dict[str, GuardPlan]:
    """The guards of a campaign by name, in order (names must be unique); each proved, as
    :func:`load_guard` says.

    >>> list(load_guards(["deepguard-calibrated", "deepguard"]))
    ['deepguard-calibrated', 'deepguard-paper']
    """
    plans: dict[str, GuardPlan] = {}
    for ref in refs:
        plan = load_guard(ref, allow_unproved=allow_unproved)
        if plan.name in plans:
            raise TestbedError(f"two campaign guards are named {plan.name!r}: rename one spec")
        plans[plan.name] = plan
    return plans


# --------------------------------------------------------------------------- signal monitors
def vehicle_stage(name: str, risk_model: Any = None) -> Any:
    """A fresh stage of vehicle signal ``name`` (``risk``: of ``risk_model``, a trained
    :class:`~deepguard.monitors.risk.RiskModel`).

    >>> vehicle_stage("cte").kind, vehicle_stage("reference").kind
    ('cross_track_error', 'reference_disagreement')
    """
    import importlib

    if name == "risk":
        from deepguard.monitors.risk import RiskSignal

        if risk_model is None:
            raise TestbedError(
                "signal risk needs a trained risk model (deepguard.testbed.risk_training"
                ".train_risk_models)"
            )
        return RiskSignal(risk_model)
    module, _, cls = VEHICLE_STAGES[name].rpartition(":")
    found = importlib.import_module(f"deepguard.monitors.{module or 'vehicle'}")
    return getattr(found, cls)()


def uncertainty_stage(driver: Any) -> Any:
    """The MC-dropout stage of an ADS driver: a copy of its model (the stage switches dropout on
    while it scores, on the guard's thread, while the ADS drives with the original) and its
    preprocessing."""
    from deepguard.monitors.uncertainty import MCDropout

    from .models import preprocess

    model = copy.deepcopy(driver.model)
    return MCDropout(model, preprocess, passes=UNCERTAINTY_PASSES, seed=0)


def signal_scores(monitor: Any, inputs: Sequence[Any]) -> np.ndarray:
    """Per-step scores of a signal monitor on a recorded run (fresh state; NaN where a step
    faulted)."""
    return np.asarray(monitor.score_batch(inputs).scores, dtype=np.float64)


def stage_and_inputs(
    name: str,
    nominal_logs: Sequence[Mapping[str, np.ndarray]],
    nominal_frames: Sequence[np.ndarray],
    driver: Any,
    risk_model: Any = None,
) -> tuple[Any, list[list[Any]]]:
    """A fresh stage of signal ``name`` (not ``novelty``) and its nominal inputs, one sequence
    per drive: the vehicle (or map, :func:`signal_inputs`) readings of the logs, or the frames
    for ``uncertainty``; ``risk_model`` for ``risk``."""
    if name in VEHICLE_STAGES:
        stage = vehicle_stage(name, risk_model)
        return stage, [signal_inputs(name, log) for log in nominal_logs]
    return uncertainty_stage(driver), [list(frames) for frames in nominal_frames]


def calibrate_signal_monitor(
    name: str, stage: Any, nominal_inputs: Sequence[Sequence[Any]], signal: Any
) -> Any:
    """A :class:`~deepguard.monitors.signals.SignalMonitor` of ``stage`` whose bands are
    ``signal``'s (a v2 spec signal), fitted on the scores of nominal runs (one sequence per
    run, each scored from a fresh state)."""
    from deepguard.monitors.signals import SignalMonitor
    from deepguard.specs import CalibrationError

    monitor = SignalMonitor(stage, name=name)
    batches = [monitor.score_batch(run) for run in nominal_inputs]
    scores = np.concatenate([np.asarray(b.scores, dtype=np.float64) for b in batches] or [[]])
    if not np.isfinite(scores).any():
        reason = next((r for b in batches for r in b.reasons if r), "no nominal input")
        raise CalibrationError(f"{name}: no nominal step could be scored ({reason})")
    monitor.fit_bands(scores[np.isfinite(scores)], signal=signal)
    return monitor


def calibrated_signals(
    plans: Mapping[str, GuardPlan],
    nominal_logs: Sequence[Mapping[str, np.ndarray]],
    nominal_frames: Sequence[np.ndarray],
    driver: Any,
    risk_model: Any = None,
) -> dict[str, dict[str, Any]]:
    """Every non-novelty signal each guard reads, calibrated for one ADS on its nominal drives
    (``nominal_logs``: their run logs; ``nominal_frames``: their frames, for ``uncertainty``;
    ``risk_model``: the trained model of ``risk``): by guard name, then signal. Guards that
    declare a signal with the same cut points share one calibrated monitor; other cut points
    get their own."""
    out: dict[str, dict[str, Any]] = {}
    done: dict[tuple[str, str], Any] = {}
    for plan in plans.values():
        mine = out.setdefault(plan.name, {})
        for name in (*plan.frame_signals, *plan.vehicle_signals):
            if name == "novelty":
                continue
            signal = plan.spec.signals[name]
            key = (name, signal.model_dump_json())
            if key not in done:
                stage, inputs = stage_and_inputs(
                    name, nominal_logs, nominal_frames, driver, risk_model
                )
                done[key] = calibrate_signal_monitor(name, stage, inputs, signal)
            mine[name] = done[key]
    return out


def reads_other_signals(plans: Mapping[str, GuardPlan]) -> bool:
    """Whether some guard reads a signal other than ``novelty`` (one calibrated on drives)."""
    return any(
        n != "novelty" for p in plans.values() for n in (*p.frame_signals, *p.vehicle_signals)
    )
