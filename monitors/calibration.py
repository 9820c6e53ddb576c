"""Threshold calibration (paper eq. 6): a Gamma fit of nominal errors, θ = F⁻¹(1 − FAR).

As SelfOracle, the location is fixed at 0 (``scipy.stats.gamma.fit(errors, floc=0)``).

>>> import numpy as np
>>> errors = np.random.default_rng(0).gamma(4.0, 0.01, size=500)
>>> cal = calibrate(errors, far=[0.05, 0.01])
>>> cal.threshold(0.05) < cal.threshold(0.01)
True
>>> round(cal.far_of(cal.threshold(0.05)), 6)
0.05
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict
from scipy import stats

from deepguard.specs import Bands, CalibrationError, ResolvedBands, Spec

__all__ = ["MIN_SAMPLES", "GammaCalibration", "calibrate", "resolve_bands"]

#: Fewest nominal errors accepted for a fit.
MIN_SAMPLES = 20


class GammaCalibration(BaseModel):
    """Result of :func:`calibrate`: the Gamma fit, its goodness of fit and the thresholds.

    ``thresholds`` lists ``(far, θ)`` pairs for the requested false-alarm rates;
    :meth:`threshold` computes θ for any other FAR from the same fit. Goodness of fit:
    ``ks_statistic`` and ``ks_pvalue`` (Kolmogorov–Smirnov test of the errors against the fit)
    and ``empirical_far``, the fraction of the calibration errors above each θ (close to the
    requested FAR when the Gamma describes the tail well).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    shape: float
    loc: float = 0.0
    scale: float
    n: int
    thresholds: tuple[tuple[float, float], ...]
    ks_statistic: float
    ks_pvalue: float
    empirical_far: tuple[float, ...] = ()
    error_mean: float
    error_std: float
    error_min: float
    error_max: float

    def threshold(self, far: float) -> float:
        """θ = F⁻¹(1 − far) of the fitted Gamma.

        >>> cal = calibrate([0.01 * (1 + i % 7) for i in range(50)], far=0.05)
        >>> cal.threshold(0.05) == cal.thresholds[0][1]
        True
        """
        if not 0.0 < far < 1.0:
            raise CalibrationError(f"a false-alarm rate must lie in (0, 1), got {far}")
        return float(stats.gamma.ppf(1.0 - far, self.shape, loc=self.loc, scale=self.scale))

    def far_of(self, error: float) -> float:
        """The expected false-alarm rate of threshold ``error`` (the fit's survival function)."""
        return float(stats.gamma.sf(error, self.shape, loc=self.loc, scale=self.scale))

    def resolve(self, bands: Bands | Spec) -> ResolvedBands:
        """Resolve a spec's bands (``scale: far`` or ``error``) into score cut points.

        >>> from deepguard.specs import load_spec, shipped_spec_path
        >>> spec = load_spec(shipped_spec_path("deepguard-calibrated"))
        >>> cal = calibrate([0.01 * (1 + i % 7) for i in range(50)])
        >>> cal.resolve(spec).source
        'far'
        """
        return resolve_bands(bands, self)


def _clean(errors: Sequence[float] | np.ndarray) -> np.ndarray:
    try:
        arr = np.asarray(errors, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"errors must be numbers: {exc}") from None
    if arr.size < MIN_SAMPLES:
        raise CalibrationError(
            f"need at least {MIN_SAMPLES} nominal errors to fit a Gamma, got {arr.size}"
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        raise CalibrationError(f"{int(bad.sum())} of {arr.size} errors are not finite (NaN/inf)")
    if (arr <= 0).any():
        raise CalibrationError(
            f"{int((arr <= 0).sum())} errors are <= 0: a Gamma fit with loc=0 needs positive errors"
        )
    if np.ptp(arr) == 0:
        raise CalibrationError("all errors are identical: cannot fit a Gamma distribution")
    return arr


def calibrate(
    errors: Sequence[float] | np.ndarray, far: float | Sequence[float] = 0.05
) -> GammaCalibration:
    """Fit ``scipy.stats.gamma`` (loc = 0) to nominal errors; θ = ppf(1 − FAR) for each FAR.

    Raises :class:`~deepguard.specs.CalibrationError` for fewer than :data:`MIN_SAMPLES` errors,
    non-finite or non-positive errors, or a FAR outside (0, 1).

    >>> import numpy as np
    >>> e = np.random.default_rng(1).gamma(2.0, 0.02, size=200)
    >>> cal = calibrate(e, far=0.05)
    >>> from scipy import stats
    >>> a, _, s = stats.gamma.fit(e, floc=0)
    >>> math.isclose(cal.threshold(0.05), stats.gamma.ppf(0.95, a, loc=0, scale=s))
    True
    """
    arr = _clean(errors)
    fars = (far,) if isinstance(far, (int, float)) else tuple(far)
    if not fars:
        raise CalibrationError("give at least one false-alarm rate")
    for f in fars:
        if not (isinstance(f, (int, float)) and 0.0 < f < 1.0):
            raise CalibrationError(f"a false-alarm rate must lie in (0, 1), got {f!r}")
    shape, loc, scale = stats.gamma.fit(arr, floc=0)
    if not (math.isfinite(shape) and math.isfinite(scale) and shape > 0 and scale > 0):
        raise CalibrationError(f"Gamma fit failed: shape={shape}, scale={scale}")
    ks = stats.kstest(arr, "gamma", args=(shape, loc, scale))
    thetas = tuple(
        (float(f), float(stats.gamma.ppf(1.0 - f, shape, loc=loc, scale=scale))) for f in fars
    )
    return GammaCalibration(
        shape=float(shape),
        loc=float(loc),
        scale=float(scale),
        n=int(arr.size),
        thresholds=thetas,
        ks_statistic=float(ks.statistic),
        ks_pvalue=float(ks.pvalue),
        empirical_far=tuple(float(np.mean(arr > t)) for _, t in thetas),
        error_mean=float(arr.mean()),
        error_std=float(arr.std()),
        error_min=float(arr.min()),
        error_max=float(arr.max()),
    )


def resolve_bands(
    bands: Bands | Spec | ResolvedBands, calibration: GammaCalibration | None = None
) -> ResolvedBands:
    """Cut points of a spec's bands; FAR-scaled bands need a calibration.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> resolve_bands(load_spec(shipped_spec_path("deepguard"))).cuts
    (0.05, 0.055, 0.059, 0.069)
    """
    if isinstance(bands, ResolvedBands):
        return bands
    if isinstance(bands, Spec):
        bands = bands.bands
    return bands.resolve(calibration.threshold if calibration is not None else None)
