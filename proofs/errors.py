"""Errors raised by :mod:`deepguard.proofs`, under the root ``DeepGuardError``.

>>> from deepguard.specs import DeepGuardError
>>> issubclass(ProofError, DeepGuardError) and issubclass(CertificateError, DeepGuardError)
True
"""

from __future__ import annotations

from deepguard.specs.errors import DeepGuardError

__all__ = ["CertificateError", "ProofError"]


class ProofError(DeepGuardError, ValueError):
    """The prover or the mutation campaign was asked for something it cannot do (an unknown
    property, a sample of no mutants)."""


class CertificateError(DeepGuardError):
    """A proof certificate does not match the spec or automaton it claims to cover."""
