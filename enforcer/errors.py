"""Errors raised by :mod:`deepguard.enforcer`, under the root ``DeepGuardError``.

>>> from deepguard.specs import DeepGuardError
>>> issubclass(EnforcerError, DeepGuardError)
True
"""

from __future__ import annotations

from deepguard.specs.errors import DeepGuardError

__all__ = ["EnforcerError"]


class EnforcerError(DeepGuardError):
    """The enforcer was used wrongly (e.g. a score given without resolved band thresholds)."""
