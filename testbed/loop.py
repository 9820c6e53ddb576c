"""The closed driving loop: one run of an ADS on a track, with injected anomalies, requirement
checks, automatic restarts, an optional guard (monitor + enforcer, stepped through
:class:`deepguard.enforcer.Guard`) with hand-over to the human model, and a CSV log.

>>> from deepguard.testbed.models import ADSDriver, build_model
>>> cfg = DriveConfig(steps=30, track=1001)
>>> res = drive(cfg, driver=ADSDriver(build_model("dave2"), "dave2"), log=None)
>>> res.steps
30
"""

from __future__ import annotations

import functools
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from deepguard.enforcer import Guard, GuardOutput
from deepguard.monitors.vehicle import reading_from_state
from deepguard.specs import load_spec, shipped_spec_path

from .anomalies import AnomalyConfig, AnomalyInjector
from .errors import TestbedError
from .expert import Expert, ExpertConfig, TakeoverHuman
from .handover import HandoverProtocol, HumanEvent, resume_ready
from .recording import RunRecorder, signal_cells
from .reference_readings import map_reading, needs_map
from .requirements import RequirementChecks, checks_from_spec
from .sim import FPS, ROAD_HALF_WIDTH, ZOOM_FRAMES, CarRacingSim, VehicleState


class Driver(Protocol):
    """What the loop needs from an ADS."""

    name: str

    def act(self, frame: np.ndarray, speed: float) -> np.ndarray: ...

    def reset(self) -> None: ...


class DriveConfig(BaseModel):
    """One run: model, unseen track seed, anomaly and ramp, guard on/off, hand-over timing."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    model: str = "dave2"
    track: int = 1000
    steps: int = Field(1000, ge=1, description="control steps after the 50-frame zoom-in")
    anomaly: AnomalyConfig = AnomalyConfig()
    guarded: bool = False
    spec: str = "deepguard"
    restart_on: tuple[str, ...] = ("SR1", "SR2")
    restart_back: int = Field(2, ge=0)
    human_delay: int = Field(25, ge=0, description="reaction steps before the human takes over")
    reengage_after: int = Field(150, ge=1, description="manual steps before re-engaging")
    save_frames: bool = False
    detector: str = ""
    threshold: float | None = None


@dataclass
class Misbehaviour:
    """One misbehaviour event: the frame where it started and the violated requirements."""

    frame: int
    step: int
    requirements: tuple[str, ...]
    intensity: float


@dataclass
class RunResult:
    """Summary of one run."""

    steps: int
    misbehaviours: list[Misbehaviour] = field(default_factory=list)
    laps: int = 0
    max_level: int = 0
    first_level_step: dict[int, int] = field(default_factory=dict)
    handovers: int = 0
    interventions: int = 0
    seconds: float = 0.0
    log: Path | None = None

    @property
    def misbehaved(self) -> bool:
        """Whether any requirement was violated."""
        return bool(self.misbehaviours)

    @property
    def crashes(self) -> int:
        """Number of SR2 (out of bound) events."""
        return sum("SR2" in m.requirements for m in self.misbehaviours)

    @property
    def steps_per_second(self) -> float:
        """Loop speed (control steps per wall-clock second)."""
        return self.steps / self.seconds if self.seconds else float("nan")


class _StepTrace(NamedTuple):
    """What one control step did: the inputs of its log row."""

    obs: np.ndarray
    intensity: float
    command: Any
    driver: str
    guarded: GuardOutput | None
    applied: Any
    after: VehicleState
    violated: tuple[str, ...]
    misbehaviour: bool
    restart: bool


def _verdict_numbers(verdict: Any) -> tuple[float, float]:
    """(loss, score) of a verdict for the log; NaN for what it lacks. A multi-signal guard's
    verdicts (a mapping signal -> verdict) log their first signal's (the frame monitor's) in
    these columns, and every signal's in their own (:func:`~.recording.signal_cells`)."""
    nan = float("nan")
    if isinstance(verdict, Mapping):
        verdict = next(iter(verdict.values()), None)
    if verdict is None:
        return nan, nan
    return float(getattr(verdict, "error", nan)), float(getattr(verdict, "score", nan))


def _log_row(sim: CarRacingSim, t: _StepTrace) -> dict[str, Any]:
    """The log row of step ``t`` (columns: :data:`~deepguard.testbed.recording.FIELDS`)."""
    d = None if t.guarded is None else t.guarded.decision
    loss, score = _verdict_numbers(None if t.guarded is None else t.guarded.verdict)
    return {
        "frameId": sim.frame_id,
        "lap": sim.lap,
        "intensity": t.intensity,
        "loss": loss,
        "score": score,
        "band": "" if d is None else d.band,
        "steering": t.command[0],
        "throttle": t.command[1],
        "brake": t.command[2],
        "speed": t.after.speed,
        "cte": t.after.cte,
        "heading_error": t.after.heading_error,
        "wheels_off": t.after.wheels_off_road,
        "crashed": "SR2" in t.violated,
        "misbehaviour": t.misbehaviour,
        "violated": "|".join(t.violated),
        "restart": t.restart,
        "level": 0 if d is None else d.level,
        "state": "" if d is None else d.state,
        "mode": "auto" if d is None else d.mode,
        "warning": False if d is None else d.warning,
        "handover": False if d is None else d.handover,
        "intervened": False if d is None else d.intervened,
        "edited_steering": t.applied[0],
        "edited_throttle": t.applied[1],
        "edited_brake": t.applied[2],
        "driver": t.driver,
    }


@dataclass
class _Run:
    """The parts and the running state of one :func:`drive` run."""

    config: DriveConfig
    driver: Driver
    human: Any
    guard: Guard | None
    checks: RequirementChecks
    inject: AnomalyInjector
    sim: CarRacingSim
    rec: RunRecorder | None
    res: RunResult
    protocol: HandoverProtocol
    violated_before: set[str] = field(default_factory=set)
    event: HumanEvent = "none"

    def step(self, frame: np.ndarray, step: int) -> np.ndarray:
        """Control step ``step`` from ``frame``; returns the next frame."""
        obs = self.inject(frame, step)
        state = self.sim.state()
        speed = state.speed
        intensity = self.inject.intensity(step)
        # the monitors score the frame on the second core while the driver computes O
        pending = None if self.guard is None else self.guard.score_async(obs)
        proposed = None  # shadow mode: what the ADS would command while the human drives
        if self.guard is not None and self.guard.enforcer.mode == "manual":
            command, who = self.human.act(self.sim), "human"
            if self.guard.reading_signals:
                proposed = self.driver.act(obs, speed)
        else:
            command, who = self.driver.act(obs, speed), self.driver.name
        guarded = None
        if self.guard is not None and pending is not None:
            seen = command if proposed is None else proposed
            reading = self._reading(self.guard, state, seen, self.sim.track)
            guarded = self._guarded(self.guard, pending.result(), command, speed, step, reading)
        applied = command if guarded is None else np.asarray(guarded.command, dtype=np.float64)
        frame = self.sim.step(applied)
        after = self.sim.state()
        names, new, restart = self._judge(after, step, intensity)
        trace = _StepTrace(
            obs, intensity, command, who, guarded, applied, after, names, new, restart
        )
        if self.rec is not None:
            cells = signal_cells(self.rec.signals, guarded) if self.rec.signals else {}
            self.rec.write(frame=obs, **_log_row(self.sim, trace), **cells)
        if restart:
            frame = self.sim.restart(back=self.config.restart_back)
            self.violated_before = set()
            self.driver.reset()
        return frame

    @staticmethod
    def _reading(guard: Guard, state: VehicleState, command: Any, track: Any = None) -> Any:
        """The vehicle reading the guard's vehicle signals read: the state the frame was
        taken in (localization and odometry, as a real car has them) with the ADS's command
        (while the human drives, the command the ADS would have issued: the ADS runs in shadow
        mode, so that a signal of its competence, such as ``reference``, can tell when it may
        resume); ``None`` for a guard without vehicle signals. An unusable reading is a fault of
        the signals that read it, never an exception."""
        if not guard.reading_signals:
            return None
        if track is not None and needs_map(guard.reading_signals):  # pose + map: reference, risk
            return map_reading(track, state, float(command[0]))
        return reading_from_state(state, float(command[0]), 1.0 / FPS, ROAD_HALF_WIDTH)

    def _guarded(
        self,
        guard: Guard,
        verdict: Any,
        command: Any,
        speed: float,
        step: int,
        reading: Any = None,
    ) -> GuardOutput:
        """Decide on the frame's ``verdict`` and the vehicle ``reading`` (the guard's monitors
        score it) and the ADS's or the human's command; tally; answer hand-overs."""
        g = guard.decide(verdict, tuple(command), speed, human=self.event, reading=reading)
        d, res = g.decision, self.res
        res.interventions += int(d.intervened)
        res.max_level = max(res.max_level, d.level)
        if d.level:
            res.first_level_step.setdefault(d.level, step)
        nominal = not d.fault and nominal_band(d.band, guard.enforcer.automaton)
        ready = resume_ready(d.state, guard.enforcer.automaton)  # None: no resume rule
        self.event = self.protocol.update(d.mode, d.handover, nominal, ready)
        if self.event == "reengage":
            self.driver.reset()
        return g

    def _judge(
        self, after: VehicleState, step: int, intensity: float
    ) -> tuple[tuple[str, ...], bool, bool]:
        """(violated requirements, new misbehaviour?, restart?) after a step."""
        names = tuple(c.name for c in self.checks.violated(after))
        new = bool(set(names) - self.violated_before)
        restart = False
        if new:
            self.res.misbehaviours.append(Misbehaviour(self.sim.frame_id, step, names, intensity))
            restart = bool(set(names) & set(self.config.restart_on))
        self.violated_before = set(names)
        return names, new, restart

    def finish(self, seconds: float) -> RunResult:
        """Close the simulator and the log; the run's summary."""
        self.res.seconds = seconds
        self.res.laps = self.sim.lap
        self.res.handovers = self.protocol.requests
        if self.guard is not None:
            self.guard.close()
        self.sim.close()
        if self.rec is not None:
            self.rec.close()
        return self.res


def nominal_band(band: str, automaton: Any) -> bool:
    """Whether a decision's ``band`` (a label such as ``novelty=N drift=B1``) is all-nominal:
    every signal in its lowest band ``N``.

    >>> nominal_band("novelty=N drift=N", None), nominal_band("novelty=N drift=B1", None)
    (True, False)
    """
    return bool(band) and all(part.endswith("=N") for part in band.split())


def _recorder(
    config: DriveConfig, driver: str, guard: Guard | None, log: str | os.PathLike[str] | None
) -> RunRecorder | None:
    """The run's CSV log (``None`` without ``log``), its constant columns filled in; a guarded
    run of a multi-signal guard has every signal's score and band columns too."""
    if log is None:
        return None
    monitor = None if guard is None or isinstance(guard.monitor, Mapping) else guard.monitor
    threshold = config.threshold
    if threshold is None and monitor is not None and getattr(monitor, "bands", None) is not None:
        threshold = float(monitor.bands.cuts[0])  # θ of B1
    detector = config.detector or getattr(getattr(monitor, "detector", None), "name", "") or ""
    return RunRecorder(
        log,
        save_frames=config.save_frames,
        signals=guard.signal_names if guard is not None and config.guarded else (),
        model=driver,
        detector=detector,
        threshold="" if threshold is None else threshold,
        track=config.track,
        anomaly=config.anomaly.kind,
    )


@functools.cache
def requirement_checks(spec: str) -> RequirementChecks:
    """The requirement checks of shipped spec ``spec`` (the paper spec that judges every run),
    read and compiled once per process.

    >>> requirement_checks("deepguard").names
    ('SR1', 'SR2')
    """
    return checks_from_spec(load_spec(shipped_spec_path(spec)))


def _start(
    config: DriveConfig,
    driver: Driver,
    guard: Guard | None,
    log: str | os.PathLike[str] | None,
    human: Any,
) -> tuple[_Run, np.ndarray]:
    """Everything a run needs, reset, and the first frame after the zoom-in."""
    checks = requirement_checks(config.spec)
    if config.guarded and guard is None:
        raise TestbedError("a guarded run needs a guard (monitors and an enforcer)")
    human = human or TakeoverHuman(Expert(ExpertConfig()))
    inject = AnomalyInjector(config.anomaly)
    sim = CarRacingSim(seed=config.track)
    frame = sim.reset()
    for _ in range(ZOOM_FRAMES):
        frame = sim.step(np.array([0.0, 0.0, 0.0]))
    driver.reset()
    if guard is not None:  # reset even when the run is unguarded
        guard.reset()
    run = _Run(
        config=config,
        driver=driver,
        human=human,
        guard=guard if config.guarded else None,
        checks=checks,
        inject=inject,
        sim=sim,
        rec=_recorder(config, driver.name, guard, log),
        res=RunResult(steps=config.steps, log=Path(log) if log is not None else None),
        protocol=HandoverProtocol(config.human_delay, config.reengage_after),
    )
    return run, frame


def drive(
    config: DriveConfig,
    driver: Driver,
    guard: Guard | None = None,
    log: str | os.PathLike[str] | None = None,
    progress: bool = False,
    human: Any = None,
) -> RunResult:
    """Run ``driver`` for ``config.steps`` steps; guarded by ``guard`` when ``config.guarded``.

    The 50 zoom-in frames are a warm-up (the car stands still, not logged). After a
    misbehaviour of a requirement in ``restart_on`` the car restarts at rest on the centreline.
    Guarded: the :class:`~deepguard.enforcer.Guard` (built by
    :func:`~deepguard.testbed.guard_builder.build_guard`, or any) scores the (anomalous)
    frame — on a thread of its own while the driver computes O
    (:meth:`~deepguard.enforcer.Guard.score_async`) — and edits O → O′; the human (by default
    :class:`~deepguard.testbed.expert.TakeoverHuman`: the expert, at walking pace until the car
    is back on the centre and aligned) answers hand-over requests as
    :class:`~deepguard.testbed.handover.HandoverProtocol` says: takes over ``human_delay`` steps
    after a request, drives ``reengage_after`` steps, then re-engages the ADS at a nominal
    verdict — or, for a guard with a ``resume:`` rule, as soon as the rule's evidence allows it
    (:func:`~deepguard.testbed.handover.resume_ready`).

    A multi-signal (spec v2) guard's monitors of vehicle signals
    (:class:`~deepguard.enforcer.OnReading`) read, each step, the vehicle state the frame was
    taken in (localization and odometry, as a real car has them) with the command just issued
    (:class:`~deepguard.monitors.vehicle.VehicleReading`); the log keeps every signal's score
    and band.
    """
    from tqdm import tqdm

    run, frame = _start(config, driver, guard, log, human)
    t0 = time.perf_counter()
    for step in tqdm(range(config.steps), disable=not progress, desc=f"drive {driver.name}"):
        frame = run.step(frame, step)
    return run.finish(time.perf_counter() - t0)
