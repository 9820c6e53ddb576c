"""Absolute floors of the spec language: safety bounds that no spec can lower (issue 19).

The checker's properties ``absolute_floors``, ``handover_brakes`` and ``dwell_floor``
(docs/properties.md) hold every spec to them; a spec may be stricter, never laxer.

* :data:`MIN_EMERGENCY_BRAKE` — the brake an emergency stop applies at least: the top level,
  and any action named ``emergency_brake``, output throttle 0 and at least this brake in every
  speed zone. Half the brake: the paper's emergency brake is 0.8; a "brake" of 0.02 is none.
* :data:`MAX_STOP_SPEED` — *stopped* (safe to hand over) means at most this speed, m/s (walking
  pace is ~1.4 m/s; the paper uses 0.5).
* :data:`MIN_BRAKE_DWELL_S` — a level that brakes holds for at least this many seconds of calm
  steps before it recovers: the paper's own 25 frames at 50 fps; a brake released sooner pulses.
  A self-healing first level remembers the anomalies it tolerated at least as long (the
  compiler forgets them after ``max(recover_after, 0.5 s)`` calm steps): an anomaly that
  returns sooner is counted, not healed again. Steps are ``1 / timing.fps`` s: ``GuardedEnv``
  refuses an environment that declares another frame rate.

>>> MIN_EMERGENCY_BRAKE, MAX_STOP_SPEED, MIN_BRAKE_DWELL_S
(0.5, 1.0, 0.5)
"""

from __future__ import annotations

MIN_EMERGENCY_BRAKE = 0.5
MAX_STOP_SPEED = 1.0
MIN_BRAKE_DWELL_S = 0.5
