"""The runnable examples in the monitors' docstrings stay correct."""

from __future__ import annotations

import doctest
import importlib

import pytest

MODULES = ["calibration", "cli", "data", "detectors", "filters", "monitor", "preprocess", "errors"]


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(f"deepguard.monitors.{name}")
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
