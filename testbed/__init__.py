"""DeepGuard testbed: a closed CarRacing-v3 driving loop with DAVE-2/Epoch/Chauffeur,
injected weather, requirement checks from the spec, recording, and a gymnasium wrapper.

Importing this package is light (no torch, no gymnasium); the submodules load them lazily:

* :mod:`.sim` — CarRacing adapter (headless, seeded), :class:`~.sim.VehicleState`, restarts
* :mod:`.expert` — pure-pursuit expert, steering noise, delayed human model
* :mod:`.data` — nominal data collection into the cache (``runs/cache``)
* :mod:`.names`, :mod:`.networks`, :mod:`.models` — DAVE-2, Epoch, Chauffeur: their names,
  their torch networks, behavioural cloning and :class:`~.models.ADSDriver`
* :mod:`.anomalies` — rain, fog, snow, night, day/night with intensity ramps
* :mod:`.requirements` — SR1/SR2 requirement checks compiled from a spec
* :mod:`.recording` — per-run CSV log (:data:`~.recording.FIELDS`) and frames
* :mod:`.loop` — :func:`~.loop.drive` (one run, checks, restarts, guard, hand-over, log)
* :mod:`.handover` — the human's side of a hand-over in the closed loop
* :mod:`.guards` — the compiled guards of a campaign (:class:`~.guards.GuardPlan`) and their
  signals' calibration; :mod:`.guard_builder` — the one place a guard is built
  (:func:`~.guard_builder.build_guard`: a plan and its calibrated monitors in, a ready
  :class:`deepguard.enforcer.Guard` out)
* :mod:`.guarded` — ``AnomalyEnv``, ``GuardedCarRacing`` (gymnasium; ``GuardedEnv`` and
  ``Guard`` are in :mod:`deepguard.enforcer`)
* :mod:`.sweep` — misbehaviour-rate sweeps of one driver, ``nominal_monitor``, guarded vs
  unguarded on one seed
* the evaluation pipeline (``deepguard demo`` / ``evaluate``, paper Tables 4-5):
  :mod:`.config` (campaigns) → :mod:`.artifacts` (dataset, ADS, monitors, cached) →
  :mod:`.runs` (driving the run sets into the resumable :mod:`.cells`), handed out by
  :mod:`.executors` (this process, a local process pool or Ray) → :mod:`.tables`
  (Table 4/5 rows) → :mod:`.results` (``results.json``, typed) → :mod:`.report`;
  :func:`.evaluation.run_campaign` runs them in order
* :mod:`.cli` — ``collect``, ``train-ads``, ``drive``, ``demo``, ``evaluate`` sub-commands

>>> from deepguard.testbed import TestbedError
"""

from .errors import ArtifactMissing, TestbedError

__all__ = ["ArtifactMissing", "TestbedError"]
