"""Shared fixtures and hypothesis profiles.

Profiles: ``default`` (fast, used by ``pytest``), ``ci`` (same), ``thorough`` (more examples:
``pytest --hypothesis-profile=thorough``).
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, settings

from deepguard.enforcer import Automaton, compile_spec
from deepguard.specs import GuardSpec, load_spec, shipped_spec_path

settings.register_profile(
    "default", max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
settings.register_profile("thorough", max_examples=1000, deadline=None)
settings.load_profile("default")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def paper_spec() -> GuardSpec:
    return load_spec(shipped_spec_path("deepguard"))


@pytest.fixture(scope="session")
def paper_automaton(paper_spec: GuardSpec) -> Automaton:
    return compile_spec(paper_spec)


@pytest.fixture()
def paper_document() -> dict[str, Any]:
    """The paper spec as plain data, to be edited by a test."""
    return copy.deepcopy(yaml.safe_load(shipped_spec_path("deepguard").read_text()))
