"""The closed driving loop: one run of an ADS on a track, with injected anomalies, oracles,
automatic restarts, an optional guard (monitor + enforcer) with hand-over to the human model,
and a CSV log.

>>> from deepguard.testbed.models import ADSDriver, build_model
>>> cfg = DriveConfig(steps=30, track=1001)
>>> res = drive(cfg, driver=ADSDriver(build_model("dave2"), "dave2"), log=None)
>>> res.steps
30
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from .anomalies import AnomalyConfig, AnomalyInjector
from .expert import Expert, ExpertConfig
from .oracles import oracles_from_spec
from .recording import RunRecorder
from .sim import ZOOM_FRAMES, CarRacingSim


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


def _to_verdict_fields(verdict: Any) -> tuple[float, float, Any]:
    if verdict is None:
        return float("nan"), float("nan"), ""
    return (
        float(getattr(verdict, "error", float("nan"))),
        float(getattr(verdict, "score", float("nan"))),
        getattr(verdict, "zone", ""),
    )


def drive(
    config: DriveConfig,
    driver: Driver,
    monitor: Any = None,
    enforcer: Any = None,
    log: str | os.PathLike[str] | None = None,
    progress: bool = False,
    human: Any = None,
) -> RunResult:
    """Run ``driver`` for ``config.steps`` steps; guarded when ``config.guarded``.

    The 50 zoom-in frames are a warm-up (the car stands still, not logged). After a
    misbehaviour of a requirement in ``restart_on`` the car restarts at rest on the centreline.
    Guarded: the monitor scores the (anomalous) frame, the enforcer edits O → O′; after a
    hand-over request the human (the expert by default) takes over ``human_delay`` steps later,
    drives ``reengage_after`` steps, then re-engages (when the verdict is nominal).
    """
    from tqdm import tqdm

    from deepguard.specs import load_spec, shipped_spec_path

    spec = load_spec(shipped_spec_path(config.spec))
    oracles = oracles_from_spec(spec)
    if config.guarded and (monitor is None or enforcer is None):
        from .errors import TestbedError

        raise TestbedError("a guarded run needs a monitor and an enforcer")
    human = human or Expert(ExpertConfig())
    inject = AnomalyInjector(config.anomaly)
    sim = CarRacingSim(seed=config.track)
    frame = sim.reset()
    for _ in range(ZOOM_FRAMES):
        frame = sim.step(np.array([0.0, 0.0, 0.0]))
    driver.reset()
    if monitor is not None:
        monitor.reset()
    if enforcer is not None:
        enforcer.reset()
    rec = None
    threshold = config.threshold
    if threshold is None and monitor is not None and getattr(monitor, "bands", None) is not None:
        threshold = float(monitor.bands.cuts[0])  # θ of B1
    detector = config.detector or getattr(getattr(monitor, "detector", None), "name", "") or ""
    if log is not None:
        rec = RunRecorder(
            log,
            save_frames=config.save_frames,
            model=driver.name,
            detector=detector,
            threshold="" if threshold is None else threshold,
            track=config.track,
            anomaly=config.anomaly.kind,
        )
    res = RunResult(steps=config.steps, log=Path(log) if log is not None else None)
    violated_before: set[str] = set()
    handover_at: int | None = None
    manual_steps = 0
    event = "none"
    t0 = time.perf_counter()
    for step in tqdm(range(config.steps), disable=not progress, desc=f"drive {driver.name}"):
        obs = inject(frame, step)
        st = sim.state()
        intensity = inject.intensity(step)
        decision = verdict = None
        if enforcer is not None and enforcer.mode == "manual":
            command = human.act(sim)
            drv = "human"
        else:
            command = driver.act(obs, st.speed)
            drv = driver.name
        applied = command
        if config.guarded:
            verdict = monitor.step(obs)
            decision = enforcer.step(verdict, tuple(command), st.speed, human=event)
            event = "none"
            applied = np.asarray(decision.command, dtype=np.float64)
            if decision.intervened:
                res.interventions += 1
            if decision.level > res.max_level:
                res.max_level = decision.level
            if decision.level and decision.level not in res.first_level_step:
                res.first_level_step[decision.level] = step
            if decision.mode == "manual":
                manual_steps += 1
                handover_at = None
                if manual_steps >= config.reengage_after and getattr(verdict, "zone", 0) == 0:
                    event, manual_steps = "reengage", 0
                    driver.reset()
            elif decision.handover:
                if handover_at is None:
                    handover_at = step
                    res.handovers += 1
                if step - handover_at >= config.human_delay:
                    event = "takeover"
        frame = sim.step(applied)
        after = sim.state()
        bad = oracles.check(after)
        names = tuple(o.name for o in bad)
        new = set(names) - violated_before
        restart = False
        if new:
            res.misbehaviours.append(Misbehaviour(sim.frame_id, step, names, intensity))
            if set(names) & set(config.restart_on):
                restart = True
        violated_before = set(names)
        if rec is not None:
            loss, score, band = _to_verdict_fields(verdict)
            rec.write(
                frame=obs,
                frameId=sim.frame_id,
                lap=sim.lap,
                intensity=intensity,
                loss=loss,
                score=score,
                band=band if decision is None else decision.band,
                steering=command[0],
                throttle=command[1],
                brake=command[2],
                speed=after.speed,
                cte=after.cte,
                wheels_off=after.wheels_off_road,
                crashed="SR2" in names,
                misbehaviour=bool(new),
                violated="|".join(names),
                restart=restart,
                level=0 if decision is None else decision.level,
                state="" if decision is None else decision.state,
                mode="auto" if decision is None else decision.mode,
                warning=False if decision is None else decision.warning,
                handover=False if decision is None else decision.handover,
                intervened=False if decision is None else decision.intervened,
                edited_steering=applied[0],
                edited_throttle=applied[1],
                edited_brake=applied[2],
                driver=drv,
            )
        if restart:
            frame = sim.restart(back=config.restart_back)
            violated_before = set()
            driver.reset()
    res.seconds = time.perf_counter() - t0
    res.laps = sim.lap
    sim.close()
    if rec is not None:
        rec.close()
    return res
