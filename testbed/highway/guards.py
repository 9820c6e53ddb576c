"""The guards of a highway campaign: a v2 spec over the highway signals (``novelty``,
``uncertainty``, ``ttc``, ``headway``, ``offset``; :mod:`.signals`), compiled and proved
(:func:`deepguard.testbed.guards.proved_automaton`: only proved guards run), and its monitors
calibrated on the ADS's nominal drives by the monitors' own rules
(:meth:`SignalMonitor.fit_bands <deepguard.monitors.signals.SignalMonitor.fit_bands>`: FAR
cuts by the zero-inflated Gamma, ``scale: error`` cuts as written; ``novelty`` rebanded by
:func:`deepguard.testbed.guard_builder.banded_camera`).

>>> plan = load_highway_guard("examples/specs/highway-traffic.yaml")
>>> plan.name, plan.signals, plan.stop_level
('highway-traffic', ('novelty', 'ttc', 'offset'), 4)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from deepguard.testbed.errors import TestbedError

from .signals import VEHICLE_SIGNALS, CameraView, vehicle_monitor

__all__ = [
    "HIGHWAY_SIGNALS",
    "HighwayGuardPlan",
    "NominalScores",
    "build_highway_guard",
    "load_highway_guard",
    "uncertainty_monitor",
]

#: Every signal a highway guard may read.
HIGHWAY_SIGNALS = ("novelty", "uncertainty", *VEHICLE_SIGNALS)
#: MC-dropout passes of the ``uncertainty`` signal.
PASSES = 8


@dataclass(frozen=True)
class HighwayGuardPlan:
    """One proved guard of a campaign."""

    name: str
    source: str
    spec: Any
    automaton: Any

    @property
    def signals(self) -> tuple[str, ...]:
        """The signals the spec reads, in its order."""
        return tuple(self.spec.signal_names)

    @property
    def stop_level(self) -> int:
        """The lowest level that brakes to a stop or hands over (a guard *stop*)."""
        from deepguard.testbed.guards import STOPPING_ACTIONS

        for i, level in enumerate(self.spec.levels, start=1):
            if set(level.actions) & STOPPING_ACTIONS:
                return i
        return len(self.spec.levels) + 1

    @property
    def recover_after(self) -> int:
        """The longest calm stretch a recovering level waits."""
        own = [lv.recover_after for lv in self.spec.levels if lv.recover_after is not None]
        return int(max([self.spec.timing.recover_after, *own]))

    @property
    def latched_states(self) -> tuple[str, ...]:
        """States left only by a human event."""
        levels = self.spec.levels
        return (*[lv.name for lv in levels[:-1] if lv.latched], levels[-1].name, "DISENGAGED")


def load_highway_guard(
    ref: str, *, fps: float = 5.0, allow_unproved: bool = False
) -> HighwayGuardPlan:
    """Load, check the signals and the frame rate (``timing.fps`` must be the control rate
    ``fps``) of, compile and prove the guard spec at ``ref``."""
    from deepguard.specs import load_spec
    from deepguard.testbed.guards import proved_automaton

    path = Path(ref)
    if not path.is_file():
        raise TestbedError(f"highway guard {ref!r}: no such spec file")
    spec = load_spec(path)
    unknown = [s for s in spec.signal_names if s not in HIGHWAY_SIGNALS]
    if unknown:
        raise TestbedError(
            f"guard {spec.name!r} ({path}) reads {unknown}; the highway testbed provides "
            f"{', '.join(HIGHWAY_SIGNALS)}"
        )
    if spec.timing.fps is None or abs(float(spec.timing.fps) - fps) > 1e-9:
        raise TestbedError(
            f"guard {spec.name!r} ({path}) is proved for timing.fps {spec.timing.fps}, but the "
            f"highway policy runs at {fps:g} Hz: set timing.fps: {fps:g}"
        )
    automaton = proved_automaton(spec, allow_unproved=allow_unproved)
    return HighwayGuardPlan(spec.name, str(path), spec, automaton)


def uncertainty_monitor(model: Any) -> Any:
    """An unbanded MC-dropout monitor of the ADS's acceleration (output 1), T = 8 passes."""
    from deepguard.monitors.signals import SignalMonitor
    from deepguard.monitors.uncertainty import MCDropout

    from .ads import preprocess

    stage = MCDropout(model, preprocess, passes=PASSES, output_index=1, seed=0)
    return SignalMonitor(stage, name="uncertainty")


class NominalScores:
    """Each signal's scores on the ADS's nominal calibration drives, computed once."""

    def __init__(self, model: Any, observations: Sequence[Sequence[Any]], readings: Any) -> None:
        self.model, self.observations, self.readings = model, observations, readings
        self._scores: dict[str, list[np.ndarray]] = {}

    def of(self, name: str) -> list[np.ndarray]:
        """Per calibration drive, the finite scores of signal ``name``."""
        if name not in self._scores:
            if name == "uncertainty":
                mon, runs = uncertainty_monitor(self.model), self.observations
            else:
                mon, runs = vehicle_monitor(name), self.readings
            batches = [mon.score_batch(list(run)).scores for run in runs]
            self._scores[name] = [b[np.isfinite(b)] for b in batches]
        return self._scores[name]


def signal_monitor(name: str, signal: Any, model: Any, nominal: NominalScores) -> Any:
    """The monitor of ``name`` banded by the spec's ``signal`` on the nominal scores."""
    mon = uncertainty_monitor(model) if name == "uncertainty" else vehicle_monitor(name)
    mon.fit_bands(nominal.of(name), signal=signal)
    return mon


def build_highway_guard(
    plan: HighwayGuardPlan, camera: Any, model: Any, nominal: NominalScores
) -> tuple[dict[str, Any], Any]:
    """(monitors by signal, a fresh enforcer banded by them) for ``plan``: what
    :func:`~.loop.drive_run` and :class:`~deepguard.enforcer.gym.GuardedEnv` take."""
    from deepguard.enforcer import OnReading
    from deepguard.testbed.guard_builder import banded_camera, banded_enforcer

    monitors: dict[str, Any] = {}
    bands: dict[str, Any] = {}
    for name in plan.signals:
        signal = plan.spec.signals[name]
        if name == "novelty":
            banded = banded_camera(camera, signal)
            monitors[name], bands[name] = CameraView(banded), banded.bands
        elif name == "uncertainty":
            mon = signal_monitor(name, signal, model, nominal)
            monitors[name], bands[name] = mon, mon.bands
        else:
            mon = signal_monitor(name, signal, model, nominal)
            monitors[name], bands[name] = OnReading(mon), mon.bands
    return monitors, banded_enforcer(plan.automaton, bands)
