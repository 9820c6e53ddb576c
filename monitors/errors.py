"""Errors raised by :mod:`deepguard.monitors`, all under the single root ``DeepGuardError``.

>>> from deepguard.specs import DeepGuardError
>>> issubclass(ArtifactError, DeepGuardError) and issubclass(DetectorError, DeepGuardError)
True
"""

from __future__ import annotations

from deepguard.specs import CalibrationError, DeepGuardError, MonitorFault

__all__ = ["ArtifactError", "CalibrationError", "DataError", "DetectorError", "MonitorFault"]


class DetectorError(DeepGuardError, ValueError):
    """A detector was configured or used wrongly (unknown name, bad option, not fitted...)."""


class ArtifactError(DeepGuardError, ValueError):
    """A saved monitor is missing, corrupted (sha256 mismatch) or does not match its metadata."""


class DataError(DeepGuardError, ValueError):
    """Frames could not be read (unknown format, missing images, inconsistent shapes)."""
