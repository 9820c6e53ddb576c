"""DeepGuard testbed: a closed CarRacing-v3 driving loop with DAVE-2/Epoch/Chauffeur,
injected weather, misbehaviour oracles from the spec, recording, and a gymnasium wrapper.

Importing this package is light (no torch, no gymnasium); the submodules load them lazily:

* :mod:`.sim` — CarRacing adapter (headless, seeded), :class:`~.sim.VehicleState`, restarts
* :mod:`.expert` — pure-pursuit expert, steering noise, delayed human model
* :mod:`.data` — nominal data collection into the cache (``runs/cache``)
* :mod:`.models` — DAVE-2, Epoch, Chauffeur in torch, behavioural cloning, :class:`ADSDriver`
* :mod:`.anomalies` — rain, fog, snow, night, day/night with intensity ramps
* :mod:`.oracles` — SR1/SR2 oracles compiled from a spec
* :mod:`.recording` — per-run CSV log and frames
* :mod:`.loop` — :func:`~.loop.drive` (one run, oracles, restarts, guard, hand-over, log)
* :mod:`.guarded` — ``GuardedEnv`` (gymnasium), ``AnomalyEnv``, ``Guard`` (plain loops)
* :mod:`.campaign` — unseen-track campaigns, ``nominal_monitor``, guarded vs unguarded
* :mod:`.cli` — ``collect``, ``train-ads``, ``drive`` sub-commands

>>> from deepguard.testbed import TestbedError
"""

from .errors import ArtifactMissing, TestbedError

__all__ = ["ArtifactMissing", "TestbedError"]
