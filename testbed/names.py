"""The ADS models and camera-monitor backends the testbed knows, by name: declared here once,
for the campaign config, the CLI choices and :func:`deepguard.testbed.models.build_model`.

A module of its own so that the CLI can offer the names without loading numpy or torch
(:mod:`.models` re-exports both names).

>>> MODEL_NAMES
('dave2', 'epoch', 'chauffeur')
"""

from __future__ import annotations

from typing import Literal, get_args

#: An ADS model's name (DAVE-2, Epoch, Chauffeur).
ModelName = Literal["dave2", "epoch", "chauffeur"]
#: Every ADS model's name, in the order of :data:`ModelName`.
MODEL_NAMES: tuple[str, ...] = get_args(ModelName)

#: A camera monitor's scoring backend (:data:`deepguard.monitors.BACKENDS`, which imports torch).
MonitorBackend = Literal["torch", "onnx", "onnx-int8"]
#: Every scoring backend, the reference first.
MONITOR_BACKENDS: tuple[str, ...] = get_args(MonitorBackend)
