"""One highway run, unguarded or guarded through the unchanged gymnasium wrapper
:class:`deepguard.enforcer.gym.GuardedEnv` around :class:`~.env.HighwayDrive`.

A run drives ``steps`` control steps (5 Hz) on one seed under one anomaly (or none), and ends
early at a collision (highway-env ends the episode). SR1 is broken in a step whose
|lateral offset| exceeds the spec's ``max_cross_track_error``, SR2 when highway-env's
``crashed`` is set; ``misbehaviour`` marks the first step of each stretch of steps that
break either (an onset, as the CarRacing logs mark each misbehaviour once). After a hand-over
request the human (the expert, :class:`~deepguard.testbed.highway.expert.LaneKeepingACC`)
takes over after 1 s (:class:`deepguard.testbed.handover.HandoverProtocol`) and gives control
back after 5 s of nominal verdicts.

The log has one row per step with the columns Table 5 reads (:mod:`deepguard.testbed.prevention`:
``misbehaviour``, ``cte`` — here the lateral offset —, ``speed``, ``state``, ``band``, ``level``,
``mode``, ``warning``, ``handover``, ``intervened``, ``edited_brake``) and the highway's own
(``collision``, ``sr1``, ``ttc``, ``headway``, ``gap``, and each guard signal's score).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from deepguard.testbed.anomalies import Ramp
from deepguard.testbed.handover import HandoverProtocol

from .anomalies import Anomaly, AnomalySpec
from .env import HighwayConfig, HighwayDrive
from .expert import LaneKeepingACC
from .signals import HighwayReading, reading_of

__all__ = ["RunSetup", "RunTrace", "drive_run", "guarded_env"]

#: The human's reaction to a hand-over request (steps at 5 Hz) and the manual stretch before
#: giving control back.
HUMAN_DELAY, REENGAGE_AFTER = 5, 25


@dataclass(frozen=True)
class RunSetup:
    """What one run is driven under: the seed, the anomaly (None: nominal), its ramp, the
    number of steps, the SR1 limit and the environment."""

    seed: int
    anomaly: AnomalySpec | None
    ramp: Ramp
    steps: int
    max_offset: float = 1.0
    env: HighwayConfig = field(default_factory=HighwayConfig)

    def make_env(self) -> HighwayDrive:
        """The environment of the run, its anomaly's hooks installed."""
        if self.anomaly is None:
            return HighwayDrive(self.env)
        anomaly = Anomaly(self.anomaly, self.ramp, seed=self.seed)
        return HighwayDrive(self.env, view_effect=anomaly.view, traffic_effect=anomaly.traffic)


@dataclass
class RunTrace:
    """A driven run: its log columns, and (``keep_inputs``) every step's observation and
    vehicle reading and the ADS's command, for offline scoring and open-loop replays."""

    log: dict[str, np.ndarray]
    observations: list[Any] = field(default_factory=list)
    readings: list[HighwayReading] = field(default_factory=list)
    commands: list[np.ndarray] = field(default_factory=list)
    seconds: float = 0.0


def _reading_fn(env: HighwayDrive, steering: list[float]) -> Callable[[Any], HighwayReading]:
    def read(_: Any) -> HighwayReading:
        return reading_of(env.state(), steering[0], env.config.dt, env.lane_half_width)

    return read


def guarded_env(env: HighwayDrive, guard_monitors: dict[str, Any], enforcer: Any) -> Any:
    """``env`` wrapped by :class:`~deepguard.enforcer.gym.GuardedEnv`: the frame monitors
    score each observation, the :class:`~deepguard.enforcer.OnReading` ones the vehicle
    reading; the control rate is the policy's, not highway-env's video rate."""
    from deepguard.enforcer.gym import GuardedEnv

    steering = [0.0]
    genv = GuardedEnv(
        env,
        guard_monitors,
        enforcer,
        speed_fn=lambda e: e.state().speed,
        reading_fn=_reading_fn(env, steering),
        control_fps=env.config.policy_hz,
    )
    genv.steering = steering  # the reading's steering: the ADS's previous command
    return genv


def _score(verdict: Any) -> float:
    score = getattr(verdict, "score", math.nan)
    return float(score) if score is not None else math.nan


def drive_run(
    setup: RunSetup,
    ads: Any,
    guard: tuple[dict[str, Any], Any] | None = None,
    *,
    keep_inputs: bool = False,
) -> RunTrace:
    """Drive one run with ``ads`` (``act(obs) -> command``), unguarded or with ``guard`` =
    (monitors by signal, enforcer).

    >>> from deepguard.testbed.anomalies import Ramp
    >>> class Cruise:
    ...     def reset(self): pass
    ...     def act(self, obs): return np.array([0.0, 0.1, 0.0])
    >>> setup = RunSetup(seed=1, anomaly=AnomalySpec(kind="noise"), ramp=Ramp(start=0),
    ...                  steps=3, env=HighwayConfig(vehicles=2))
    >>> trace = drive_run(setup, Cruise(), keep_inputs=True)
    >>> trace.log["misbehaviour"].tolist(), len(trace.readings), str(trace.log["mode"][0])
    ([0, 0, 0], 3, 'auto')
    """
    env = setup.make_env()
    expert = LaneKeepingACC(env=env.config)
    runner = env if guard is None else guarded_env(env, *guard)
    signals = () if guard is None else tuple(guard[0])
    protocol = HandoverProtocol(HUMAN_DELAY, REENGAGE_AFTER)
    obs, _ = runner.reset(seed=setup.seed)
    ads.reset()
    rows: list[dict[str, Any]] = []
    trace = RunTrace(log={})
    t0 = time.perf_counter()
    mode, was_failing = "auto", False
    for step in range(setup.steps):
        state = env.state()
        command = ads.act(obs) if mode == "auto" else expert.act(state)
        if keep_inputs:
            trace.observations.append(obs)
            half = env.lane_half_width
            trace.readings.append(reading_of(state, command[0], env.config.dt, half))
            trace.commands.append(command)
        if guard is not None:
            runner.steering[0] = float(command[0])
        obs, _, terminated, _, info = runner.step(command)
        after = env.state()
        row = {
            "step": step,
            "speed": state.speed,
            "cte": after.offset,
            "ttc": min(state.ttc, 1e6),
            "headway": min(state.headway, 1e6),
            "gap": min(state.gap, 1e6),
            "collision": int(after.crashed),
            "sr1": int(abs(after.offset) > setup.max_offset),
            "throttle": float(command[1]),
            "brake": float(command[2]),
        }
        failing = bool(row["collision"] or row["sr1"])
        row["misbehaviour"] = int(failing and not was_failing)  # onsets, as CarRacing logs them
        was_failing = failing
        if guard is None:
            row.update(state="NOMINAL", band="N", level=0, mode="auto", warning=0)
            row.update(handover=0, intervened=0, edited_brake=0.0)
        else:
            g = info["deepguard"]
            verdicts = g["verdict"]
            row.update(state=g["state"], band=g["band"], level=g["level"], mode=g["mode"])
            row.update(warning=int(g["warning"]), handover=int(g["handover"]))
            row.update(intervened=int(g["intervened"]))
            row["edited_brake"] = float(g["edited_action"][2]) if g["intervened"] else 0.0
            for name in signals:
                row[f"score_{name}"] = _score(verdicts.get(name))
            nominal = all(getattr(v, "zone", 1) == 0 for v in verdicts.values())
            mode = g["mode"]
            event = protocol.update(mode, bool(g["handover"]), nominal)
            if event != "none":
                runner.human_event(event)
                mode = "manual" if event == "takeover" else "auto"
        rows.append(row)
        if terminated:
            break
    trace.seconds = time.perf_counter() - t0
    runner.close()
    trace.log = {k: np.asarray([r[k] for r in rows]) for k in rows[0]}
    return trace
