"""The facade's own errors (they derive from the one root, :class:`deepguard.specs.DeepGuardError`).

>>> from deepguard.specs import DeepGuardError
>>> issubclass(GuardPropertyError, DeepGuardError), issubclass(GuardPropertyError, AssertionError)
(True, True)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from deepguard.specs import DeepGuardError


class GuardPropertyError(DeepGuardError, AssertionError):
    """A guard under test (:mod:`deepguard.testing`) broke a runtime property; the message
    prints the trace step by step. ``violations`` and ``trace`` hold what was found and the
    (shrunk) input sequence. An ``AssertionError``, so pytest reports it as a failed test."""

    def __init__(self, message: str, violations: Sequence[Any], trace: Sequence[Any]) -> None:
        super().__init__(message)
        self.violations = tuple(violations)
        self.trace = tuple(trace)
