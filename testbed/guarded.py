"""The guard on gymnasium CarRacing: ``AnomalyEnv`` injects weather on the observations of any
gymnasium env, ``GuardedCarRacing`` is :class:`deepguard.enforcer.gym.GuardedEnv` with
CarRacing's speed and zoom-in (wrap ``AnomalyEnv`` inside it). This module imports gymnasium.

>>> import numpy as np
>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.proofs import prove
>>> from deepguard.specs import Verdict, load_spec, shipped_spec_path
>>> from deepguard.testbed.anomalies import AnomalyConfig, Ramp
>>> from deepguard.testbed.sim import make_env
>>> class Foggy:  # a monitor that flags every frame as B3
...     def reset(self): pass
...     def step(self, frame): return Verdict(zone=4, score=1.0, error=1.0)
>>> spec = load_spec(shipped_spec_path())
>>> fog = AnomalyConfig(kind="fog", ramp=Ramp(start=0))
>>> enforcer = Enforcer(prove(compile_spec(spec)))
>>> env = GuardedCarRacing(AnomalyEnv(make_env(), fog), Foggy(), enforcer)
>>> _ = env.reset(seed=1)
>>> _, _, _, _, info = env.step(np.array([0.0, 1.0, 0.0]))
>>> info["deepguard"]["level"], info["deepguard"]["edited_action"].tolist()
(3, [0.0, 0.0, 0.8])
>>> env.close()
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym

from deepguard.enforcer.gym import GuardedEnv

from .anomalies import AnomalyConfig, AnomalyInjector
from .sim import ZOOM_FRAMES, car_speed


class AnomalyEnv(gym.ObservationWrapper):
    """Observation wrapper that injects an anomaly (``AnomalyConfig``) on every frame.

    The step counter (for the intensity ramp) restarts with each ``reset``.

    >>> from deepguard.testbed.anomalies import AnomalyConfig, Ramp
    >>> from deepguard.testbed.sim import make_env
    >>> env = AnomalyEnv(make_env(), AnomalyConfig(kind="fog", ramp=Ramp(start=0)))
    >>> env.reset(seed=1)[0].shape
    (96, 96, 3)
    >>> env.close()
    """

    def __init__(self, env: gym.Env, config: AnomalyConfig) -> None:
        super().__init__(env)
        self.injector = AnomalyInjector(config)
        self.t = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Reset the env and the anomaly's ramp."""
        self.t = 0
        self.injector.reset()
        return super().reset(seed=seed, options=options)

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        """Step the env; the observation carries the anomaly at this step's intensity."""
        self.t += 1
        return super().step(action)

    def observation(self, observation: Any) -> Any:
        """The observation with the anomaly injected."""
        return self.injector(observation, self.t)


class GuardedCarRacing(GuardedEnv):
    """:class:`~deepguard.enforcer.gym.GuardedEnv` for CarRacing (wrapped or not): the speed
    is the car's (:func:`~deepguard.testbed.sim.car_speed`) and the ``ZOOM_FRAMES`` frames of
    the zoom-in run unguarded after each reset (pass ``skip_frames=0`` to guard them too)."""

    def __init__(
        self,
        env: gym.Env,
        monitor: Any,
        enforcer: Any,
        skip_frames: int = ZOOM_FRAMES,
        *,
        allow_unproved: bool = False,
    ) -> None:
        super().__init__(
            env,
            monitor,
            enforcer,
            speed_fn=car_speed,
            skip_frames=skip_frames,
            allow_unproved=allow_unproved,
        )
