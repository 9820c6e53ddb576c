"""The gymnasium wrapper of the guard: ``GuardedEnv(env, monitor, enforcer, speed_fn)``.

``monitor`` may be one monitor or ``{signal name: monitor}``; its monitors
wrapped in :class:`~deepguard.enforcer.OnReading` read ``reading_fn(env)``, the vehicle reading
of the step (see :class:`~deepguard.enforcer.Guard`).

This module imports gymnasium and numpy; :mod:`deepguard.enforcer` does not, it loads this
module on the first access to ``deepguard.enforcer.GuardedEnv``.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from deepguard.specs import Verdict

from .adapters import INFO_KEY, Guard, require_frame_rate, require_proof


class _ControlRate:
    """What :func:`require_frame_rate` reads of an environment, for a given control rate."""

    def __init__(self, fps: float) -> None:
        self.metadata = {"render_fps": float(fps)}


class GuardedEnv(gym.Wrapper):
    """Gymnasium wrapper that guards the actions (steer, throttle, brake) of any agent.

    The observation the agent acted on is scored by the monitor; the enforcer edits the action
    O into O′ before the inner env sees it; ``info["deepguard"]`` holds the verdict, the
    decision and both actions. Call :meth:`human_event` (``"takeover"``, ``"reengage"``) to
    pass a driver event with the next step. ``skip_frames`` idle steps run unguarded after each
    reset (e.g. 50 for CarRacing, whose first second zooms in and is not a nominal picture).

    ``speed_fn(env)`` gives the vehicle speed in m/s: the wrapper cannot know where an env
    keeps it, so it is required (``deepguard.testbed.guarded.GuardedCarRacing`` passes
    CarRacing's). A speed that is unknown (NaN) never counts as stopped: a guard that must stop
    the vehicle keeps braking and does not disengage. Subclasses may override
    :meth:`vehicle_speed` instead.

    **Only a proved guard runs**: the enforcer's automaton must carry the stamp of
    :func:`deepguard.proofs.prove` (every property of the catalogue holds); otherwise the
    wrapper refuses it, naming the first violated property, unless ``allow_unproved=True`` —
    then it warns (:class:`~deepguard.specs.DeepGuardWarning`) and records an ``unproved`` note
    in the enforcer's audit log.

    **The control rate** checked against the spec's ``timing.fps`` is the environment's
    ``metadata["render_fps"]`` unless ``control_fps`` (control steps per second) is given. Pass
    it where the render rate is not the control rate: highway-env sets ``render_fps`` to twice
    its ``policy_frequency`` (its videos play at double speed), so a guard proved for the
    5 Hz policy would be refused there, and one written for ``render_fps`` would hold its
    dwell and recovery times for half the proved seconds.

    For a guard of several signals, ``monitor`` may be a mapping ``{signal name: monitor}``: a
    plain monitor scores the observation, one wrapped in :class:`~deepguard.enforcer.OnReading`
    the vehicle reading ``reading_fn(env)`` (e.g. ``{"drift": lateral_drift(env)}`` read by
    ``OnReading(field="drift")``), as :meth:`Guard.step <deepguard.enforcer.Guard.step>`
    says. A ``reading_fn`` that raises faults every signal read from it (the fail-safe), it
    does not stop the episode. Subclasses may override :meth:`vehicle_reading` instead.

    >>> import gymnasium as gym, numpy as np
    >>> from deepguard.enforcer import Enforcer, compile_spec
    >>> from deepguard.proofs import prove
    >>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
    >>> class Quiet:
    ...     def reset(self): pass
    ...     def step(self, frame): return Verdict(zone=0, score=0.0, error=0.0)
    >>> def speed(env): return env.unwrapped.car.hull.linearVelocity.length
    >>> spec = load_spec(shipped_spec_path())
    >>> enforcer = Enforcer(prove(compile_spec(spec)))
    >>> env = GuardedEnv(gym.make("CarRacing-v3"), Quiet(), enforcer, speed)
    >>> _ = env.reset(seed=1)
    >>> _, _, _, _, info = env.step(np.array([0.0, 0.5, 0.0]))
    >>> info["deepguard"]["state"], info["deepguard"]["intervened"]
    ('NOMINAL', False)
    >>> env.close()
    """

    def __init__(
        self,
        env: gym.Env,
        monitor: Any,
        enforcer: Any,
        speed_fn: Callable[[gym.Env], float],
        skip_frames: int = 0,
        reading_fn: Callable[[gym.Env], Any] | None = None,
        *,
        allow_unproved: bool = False,
        control_fps: float | None = None,
    ) -> None:
        super().__init__(env)
        require_proof(enforcer, allow_unproved, "GuardedEnv")
        rate = env if control_fps is None else _ControlRate(control_fps)
        require_frame_rate(enforcer, rate, "GuardedEnv")
        self.guard = Guard(monitor, enforcer)
        self.speed_fn = speed_fn
        self.reading_fn = reading_fn
        self.skip_frames = int(skip_frames)
        self._obs: Any = None
        self._event = "none"

    @property
    def monitor(self) -> Any:
        """The monitor."""
        return self.guard.monitor

    @property
    def enforcer(self) -> Any:
        """The enforcer."""
        return self.guard.enforcer

    def human_event(self, event: str) -> None:
        """Pass a driver event (``takeover``/``reengage``) with the next step."""
        self._event = event

    def vehicle_speed(self) -> float:
        """The speed the enforcer is given this step: ``speed_fn(env)``."""
        return float(self.speed_fn(self.env))

    def vehicle_reading(self) -> Any:
        """The vehicle reading of this step: ``reading_fn(env)``; a faulted verdict when it
        raises (every signal read from it then faults)."""
        if self.reading_fn is None:
            return None
        try:
            return self.reading_fn(self.env)
        except Exception as exc:  # noqa: BLE001 - a failing reading must not stop the car
            return Verdict.faulted(f"reading_fn raised {type(exc).__name__}: {exc}")

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env, run ``skip_frames`` idle steps, and start a new guarded run."""
        obs, info = self.env.reset(seed=seed, options=options)
        idle = np.zeros(self.env.action_space.shape, dtype=self.env.action_space.dtype)
        for _ in range(self.skip_frames):
            obs, *_ = self.env.step(idle)
        self.guard.reset()
        self._obs, self._event = obs, "none"
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Guard ``action``, step the env with O′, report under ``info["deepguard"]``."""
        speed, reading = self.vehicle_speed(), self.vehicle_reading()
        g = self.guard.step(self._obs, action, speed, human=self._event, reading=reading)
        self._event = "none"
        original = np.asarray(action)
        dtype = original.dtype if original.dtype.kind == "f" else np.float64
        edited = np.asarray(g.command, dtype=dtype)
        obs, reward, terminated, truncated, info = self.env.step(edited)
        self._obs = obs
        d = g.decision
        info = dict(info)
        info[INFO_KEY] = {
            "verdict": g.verdict,
            "band": d.band,
            "state": d.state,
            "level": d.level,
            "mode": d.mode,
            "warning": d.warning,
            "handover": d.handover,
            "intervened": d.intervened,
            "reason": d.reason,
            "action": original,
            "edited_action": edited,
        }
        return obs, reward, terminated, truncated, info
