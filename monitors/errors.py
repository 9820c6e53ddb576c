"""Errors and warnings of :mod:`deepguard.monitors`, under the roots ``DeepGuardError`` and
``DeepGuardWarning`` (:mod:`deepguard.specs.errors`).

>>> from deepguard.specs import DeepGuardError, DeepGuardWarning
>>> issubclass(ArtifactError, DeepGuardError) and issubclass(GammaFitWarning, DeepGuardWarning)
True
"""

from __future__ import annotations

from pydantic import ValidationError

from deepguard.specs.errors import CalibrationError, DeepGuardError, DeepGuardWarning

__all__ = [
    "ArtifactError",
    "CalibrationError",
    "DataError",
    "DetectorError",
    "GammaFitWarning",
    "MonitorFault",
    "OutputError",
    "SignalError",
    "SignalInputError",
    "one_line",
]


class MonitorFault(DeepGuardError):
    """A monitor could not score a frame; the enforcer maps this to the spec's fail-safe band."""


class DetectorError(DeepGuardError, ValueError):
    """A detector was configured or used wrongly (unknown name, bad option, not fitted...)."""


class ArtifactError(DeepGuardError, ValueError):
    """A saved monitor is missing, corrupted (sha256 mismatch) or does not match its metadata."""


class DataError(DeepGuardError, ValueError):
    """Frames could not be read (unknown format, missing images, inconsistent shapes)."""


class GammaFitWarning(DeepGuardWarning):
    """A Gamma calibration fits its nominal errors poorly (see
    :mod:`deepguard.monitors.calibration`)."""


class OutputError(DeepGuardError, ValueError):
    """An output path cannot be written (a file where a folder belongs, a missing folder...)."""


class SignalError(DeepGuardError, ValueError):
    """A signal was configured or used wrongly (e.g. MC-dropout on a model without dropout)."""


class SignalInputError(SignalError):
    """One input cannot be scored; :meth:`SignalMonitor.step` turns it into a fault verdict."""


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
