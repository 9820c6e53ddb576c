"""The runnable examples in the monitors' docstrings stay correct."""

from __future__ import annotations

import doctest
import importlib

import pytest

from deepguard.monitors import DETECTORS

MODULES = [
    "artifact",
    "calibration",
    "cli",
    "data",
    "errors",
    "filters",
    "frames",
    "monitor",
    "policy",
    "preprocess",
    "detectors",
    *(
        f"detectors.{m}"
        for m in ("base", "config", "factory", "registry", "splits", "stream", "training")
    ),
    *(f"detectors.{name}" for name in DETECTORS),  # one module per architecture
]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(f"deepguard.monitors.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
