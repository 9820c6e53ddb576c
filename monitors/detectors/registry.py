"""The detector names, declared once, and the registry of the classes that implement them.

``DetectorName`` is the one declaration; :data:`DETECTORS` is derived from it. The detector
``name`` is implemented in the module ``deepguard.monitors.detectors.<name>``, whose class
registers itself when it is defined (see :class:`~deepguard.monitors.Detector`); the module is
imported on first use, so this module (and the names) load without torch.

>>> DETECTORS
('sae', 'dae', 'denoising', 'vae', 'cae', 'lstm')
>>> detector_class("vae").__name__
'VariationalAutoencoder'
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Literal, get_args

from ..errors import DetectorError

if TYPE_CHECKING:  # pragma: no cover
    from .base import Detector

__all__ = ["DETECTORS", "DetectorName", "all_detectors", "detector_class", "register"]

DetectorName = Literal["sae", "dae", "denoising", "vae", "cae", "lstm"]
#: Every detector name, in the order the documentation and the campaigns list them.
DETECTORS: tuple[DetectorName, ...] = get_args(DetectorName)

_CLASSES: dict[str, type[Detector]] = {}


def register(cls: type[Detector]) -> type[Detector]:
    """Record ``cls`` as the implementation of ``cls.name`` (one class per name)."""
    name = cls.name
    if name not in DETECTORS:
        raise DetectorError(f"{cls.__name__}.name {name!r} is not one of {DETECTORS}")
    known = _CLASSES.get(name)
    if known is not None and known.__qualname__ != cls.__qualname__:
        raise DetectorError(f"detector {name!r} is implemented twice: {known} and {cls}")
    _CLASSES[name] = cls
    return cls


def detector_class(name: str) -> type[Detector]:
    """The class implementing detector ``name``; ``DetectorError`` for an unknown name."""
    if name not in DETECTORS:
        raise DetectorError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}")
    if name not in _CLASSES:
        importlib.import_module(f"{__package__}.{name}")
    cls = _CLASSES.get(name)
    if cls is None:
        raise DetectorError(f"module {__package__}.{name} defines no {name!r} detector")
    return cls


def all_detectors() -> dict[str, type[Detector]]:
    """Every detector class by name (importing the architectures that are not loaded yet).

    >>> list(all_detectors()) == list(DETECTORS)
    True
    """
    return {name: detector_class(name) for name in DETECTORS}
