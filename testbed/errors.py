"""Errors of the testbed, rooted at :class:`deepguard.specs.DeepGuardError`.

>>> from deepguard.specs import DeepGuardError
>>> issubclass(TestbedError, DeepGuardError)
True
"""

from __future__ import annotations

from deepguard.specs import DeepGuardError


class TestbedError(DeepGuardError):
    """The testbed was used wrongly or an artifact it needs is missing."""

    __test__ = False  # not a pytest test class


class ArtifactMissing(TestbedError, FileNotFoundError):
    """A dataset or a trained model was expected in the cache but is not there."""
