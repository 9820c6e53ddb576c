"""The one place a testbed guard is built: a compiled guard (:class:`~.guards.GuardPlan`) and
its calibrated monitors in, a ready :class:`deepguard.enforcer.Guard` out. ``drive``,
``serve udacity``, the campaigns (their cells and the open-loop replay), the sweeps and the
benchmarks all build their guards here.

Every signal of the plan gets its monitor: ``novelty`` the detector's camera monitor, banded by
the plan's own cut points (FAR cuts resolved with the monitor's calibration; the monitor as it
is when its bands already are those), every other signal its calibrated monitor
(:func:`~.guards.calibrated_signals`). Monitors of vehicle signals read the vehicle reading of
each step (:class:`~deepguard.enforcer.OnReading`), the others the camera frame. The enforcer
gets every signal's bands.

>>> from deepguard.specs import Verdict
>>> from deepguard.testbed.guards import load_guard
>>> class Calm:
...     bands = None
...     def reset(self): pass
...     def step(self, frame): return Verdict(zone=0, score=0.0, error=0.0)
>>> guard = build_guard(load_guard("deepguard"), GuardMonitors(camera=Calm(), rebanded=False))
>>> guard.step(None, (0.1, 0.5, 0.0), 12.0).decision.state
'NOMINAL'
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from deepguard.enforcer import AuditLog, Enforcer, Guard, OnReading

from .errors import TestbedError
from .guards import GuardPlan


@dataclass(frozen=True)
class GuardMonitors:
    """The calibrated monitors a guard is built from.

    ``camera``: the detector's :class:`~deepguard.monitors.Monitor` (signal ``novelty``);
    ``calibrated``: the other signals' calibrated monitors by name; ``open_audit``: opens the
    enforcer's audit log once the monitors are ready (``None``: in memory); ``rebanded``:
    whether ``novelty`` is banded by the plan's cut points (``False``: the camera monitor with
    its own bands, for a stand-in monitor without a detector); ``enforcer_backend``: the
    enforcer's (``"python"``, or ``"c"``: the generated C enforcer, see
    :class:`~deepguard.enforcer.Enforcer`)."""

    camera: Any = None
    calibrated: Mapping[str, Any] = field(default_factory=dict)
    open_audit: Callable[[], Any] | None = None
    rebanded: bool = True
    enforcer_backend: str = "python"


def banded_camera(monitor: Any, source: Any) -> Any:
    """``monitor`` banded by ``source`` (the spec's ``Signal``; FAR cuts resolved with
    the monitor's calibration): the monitor itself when its bands already are those, else the
    same detector with a copy of its filter and calibration and the new bands, scored by the
    same backend."""
    from deepguard.monitors import Monitor

    if getattr(source, "tail", "gamma") != "gamma":
        raise TestbedError(
            f"novelty: tail {source.tail!r} is not available for the camera monitor, whose FAR "
            "cuts come from its own Gamma calibration of the filtered nominal errors (leave "
            "novelty's tail out)"
        )
    calibration = monitor.calibration
    bands = source.resolve(calibration.threshold if calibration is not None else None)
    if bands == monitor.bands:
        return monitor
    return Monitor(
        monitor.detector,
        bands,
        copy.deepcopy(monitor.filter),
        calibration=calibration,
        backend=getattr(monitor, "backend", "torch"),
    )


def _signal_monitor(plan: GuardPlan, name: str, monitors: GuardMonitors, source: Any) -> Any:
    """The monitor of signal ``name`` of ``plan``."""
    if name == "novelty":
        if monitors.camera is None:
            raise TestbedError(f"guard {plan.name!r} reads novelty: it needs a camera monitor")
        return banded_camera(monitors.camera, source) if monitors.rebanded else monitors.camera
    if name not in monitors.calibrated:
        raise TestbedError(
            f"guard {plan.name!r} reads {name}, which needs a monitor calibrated on the ADS's "
            "nominal drives (a campaign calibrates it: `deepguard evaluate --guard SPEC`)"
        )
    return monitors.calibrated[name]


def build_guard(plan: GuardPlan, monitors: GuardMonitors) -> Guard:
    """A ready guard of ``plan``: every signal's monitor and a fresh enforcer banded by them
    (:class:`TestbedError` for a signal without its monitor)."""
    chosen = {
        name: _signal_monitor(plan, name, monitors, plan.spec.signals[name])
        for name in (*plan.frame_signals, *plan.vehicle_signals)
    }
    audit = monitors.open_audit() if monitors.open_audit is not None else AuditLog()
    if plan.unproved:  # run by the user's explicit choice: on record
        audit.note("unproved", spec=plan.name, why=plan.unproved)
    bands = {n: m.bands for n, m in chosen.items() if getattr(m, "bands", None) is not None}
    guarded = {
        name: OnReading(monitor) if name in plan.vehicle_signals else monitor
        for name, monitor in chosen.items()
    }
    enforcer = banded_enforcer(plan.automaton, bands, audit, monitors.enforcer_backend)
    return Guard(guarded, enforcer)


def banded_enforcer(
    automaton: Any, bands: Mapping[str, Any], audit: Any = None, backend: str = "python"
) -> Enforcer:
    """A fresh enforcer of ``automaton`` banded by every signal's ``bands``: the one place a
    testbed enforcer is made (:func:`build_guard`, and the highway testbed's guards, which
    hand monitors and enforcer to :class:`~deepguard.enforcer.gym.GuardedEnv` apart).

    >>> from deepguard.testbed.guards import load_guard
    >>> banded_enforcer(load_guard("deepguard").automaton, {}).state
    'NOMINAL'
    """
    audit = audit if audit is not None else AuditLog()
    return Enforcer(automaton, bands=dict(bands), audit=audit, backend=backend)


def camera_only(plan: GuardPlan, what: str) -> GuardPlan:
    """``plan`` when it reads only the camera's ``novelty`` (what ``drive`` and ``serve
    udacity`` feed from one saved monitor); else :class:`TestbedError` naming ``what``.

    >>> from deepguard.testbed.guards import load_guard
    >>> camera_only(load_guard("deepguard"), "drive").name
    'deepguard-paper'
    """
    extra = [s for s in (*plan.frame_signals, *plan.vehicle_signals) if s != "novelty"]
    if extra:
        raise TestbedError(
            f"{what}: guard {plan.name!r} also reads {', '.join(extra)}, which needs monitors "
            "calibrated on the ADS's nominal drives; one saved camera monitor feeds only "
            "`novelty`. Evaluate it with `deepguard evaluate --campaign C --guard SPEC` or "
            "`deepguard demo`"
        )
    return plan


def guard_of_spec(
    ref: str,
    camera: Any,
    open_audit: Callable[[], Any] | None = None,
    *,
    allow_unproved: bool = False,
    enforcer_backend: str = "python",
) -> Guard:
    """The guard of spec ``ref`` (a shipped name or a YAML path) fed by one saved camera
    monitor: ``drive --guarded``, ``serve udacity``, the sweeps and the loop benchmark. The spec
    must prove (:func:`~.guards.load_guard`), unless ``allow_unproved``."""
    from .guards import load_guard

    plan = camera_only(load_guard(ref, allow_unproved=allow_unproved), f"--spec {ref}")
    monitors = GuardMonitors(
        camera=camera, open_audit=open_audit, enforcer_backend=enforcer_backend
    )
    return build_guard(plan, monitors)
