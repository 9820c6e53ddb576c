"""``make_detector``: a detector by name, with its architecture's option defaults.

>>> make_detector("dae", epochs=3).config.epochs
3
"""

from __future__ import annotations

from typing import Any

from pydantic import ValidationError

from ..errors import DetectorError, one_line
from ..preprocess import Preprocessing
from .base import Detector
from .config import DetectorConfig
from .registry import detector_class

__all__ = ["make_detector"]

_PREPROCESSING_KEYS = tuple(Preprocessing.model_fields)


def make_detector(name: str, *, progress: bool | None = None, **options: Any) -> Detector:
    """Create a detector by name (``sae, dae, denoising, vae, cae, lstm``).

    Options: preprocessing (``input_shape``, ``crop``, ``resize``, ``scale``) and
    :class:`DetectorConfig` fields (``hidden``, ``latent``, ``window``, ``noise_std``, ``beta``,
    ``epochs``, ``batch_size``, ``lr``, ``val_fraction``, ``patience``, ``seed``, ``far``).
    ``progress=False`` hides the training bar.

    >>> make_detector("vae", latent=8).config.latent
    8
    >>> make_detector("lstm").window
    5
    >>> make_detector("nope")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    DetectorError: unknown detector 'nope'; known: sae, dae, denoising, vae, cae, lstm
    """
    cls = detector_class(name)
    pre_opts = {k: options.pop(k) for k in _PREPROCESSING_KEYS if k in options}
    options = {**cls.default_options, **options}
    try:
        pre = Preprocessing(**pre_opts)
        cfg = DetectorConfig(name=cls.name, **options)
    except ValidationError as exc:
        raise DetectorError(f"bad options for detector {name!r}: {one_line(exc)}") from None
    det = cls(cfg, pre)
    if progress is not None:
        det.progress = progress
    return det
