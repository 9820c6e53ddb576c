"""Shared fixtures of the testbed tests (tiny runs, one torch thread)."""

from __future__ import annotations

import pytest


@pytest.fixture(autouse=True, scope="session")
def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


@pytest.fixture
def spec():
    from deepguard.specs import load_spec, shipped_spec_path

    return load_spec(shipped_spec_path("deepguard"))
