"""Errors raised by :mod:`deepguard.monitors`, all under the single root ``DeepGuardError``.

>>> from deepguard.specs import DeepGuardError
>>> issubclass(ArtifactError, DeepGuardError) and issubclass(DetectorError, DeepGuardError)
True
"""

from __future__ import annotations

from pydantic import ValidationError

from deepguard.specs import CalibrationError, DeepGuardError, MonitorFault

__all__ = [
    "ArtifactError",
    "CalibrationError",
    "DataError",
    "DetectorError",
    "GammaFitWarning",
    "MonitorFault",
    "OutputError",
    "one_line",
]


class DetectorError(DeepGuardError, ValueError):
    """A detector was configured or used wrongly (unknown name, bad option, not fitted...)."""


class ArtifactError(DeepGuardError, ValueError):
    """A saved monitor is missing, corrupted (sha256 mismatch) or does not match its metadata."""


class DataError(DeepGuardError, ValueError):
    """Frames could not be read (unknown format, missing images, inconsistent shapes)."""


class GammaFitWarning(UserWarning):
    """A Gamma calibration fits its nominal errors poorly (see
    :mod:`deepguard.monitors.calibration`)."""


class OutputError(DeepGuardError, ValueError):
    """An output path cannot be written (a file where a folder belongs, a missing folder...)."""


def one_line(exc: ValidationError) -> str:
    """A pydantic validation error as one line: ``field: message; ...``.

    >>> from pydantic import BaseModel
    >>> class M(BaseModel):
    ...     x: int
    >>> try:
    ...     M(x="a")
    ... except ValidationError as exc:
    ...     print(one_line(exc))
    x: Input should be a valid integer, unable to parse string as an integer
    """
    parts = []
    for err in exc.errors():
        where = ".".join(str(p) for p in err.get("loc", ()))
        parts.append(f"{where}: {err['msg']}" if where else str(err["msg"]))
    return "; ".join(parts)
