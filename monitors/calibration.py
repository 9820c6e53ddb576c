"""Threshold calibration (paper eq. 6): a Gamma fit of nominal errors, θ = F⁻¹(1 − FAR).

As SelfOracle, the location is fixed at 0 (``scipy.stats.gamma.fit(errors, floc=0)``).

A degenerate fit is never used silently. :func:`calibrate` raises ``CalibrationError`` when

- the fit fails or gives non-finite parameters (e.g. errors near 1e308);
- a θ is not finite (e.g. FAR 1e-300);
- a θ exceeds :data:`MAX_EXTRAPOLATION` (10) times the largest nominal error: the Gamma's tail
  extrapolated an order of magnitude past the data;
- the θ at FAR 0.05 or at a requested FAR exceeds :data:`MAX_QUANTILE_RATIO` (3) times the
  empirical (1 − FAR) quantile of the errors, checked where at least :data:`MIN_TAIL_COUNT` (5)
  errors lie above that quantile (n·FAR ≥ 5): a few extreme errors inflate the fitted tail
  (one outlier of 10⁶ among 200 errors of 0.04 gives θ = 28,690, 4·10⁵ times the quantile,
  where the honest θ is 0.075; on Gamma samples of n ≥ 20 the ratio stayed below 2.8);
- with fewer errors (n·FAR < 5, e.g. 20 ≤ n < 100 at FAR 0.05) the same check runs at the
  smallest FAR the data support, 5/n, against :data:`MAX_SMALL_SAMPLE_RATIO` (5) times the
  empirical (1 − 5/n) quantile: 49 errors of about 0.04 plus one of 10⁴ gave θ = 1163 at FAR
  0.05 (the ratio at FAR 0.1 is about 10⁴); on 5000 Gamma samples of n = 20 the ratio passed
  5 only for a shape as skewed as 0.3 (0.14 %), never for a shape ≥ 0.5.

It warns (:class:`GammaFitWarning`, naming the Kolmogorov–Smirnov statistic D and its p-value)
when D > :data:`WARN_KS_STATISTIC` (0.1) with p < :data:`WARN_PVALUE` (0.01): the Gamma
describes the errors only roughly, so the false-alarm rates are approximate. (The p-value ignores
that the parameters were fitted, so it is a lenient screen, not a test.)
:meth:`GammaCalibration.threshold` applies the first three θ rules to every other FAR.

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
import warnings
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict
from scipy import stats

from deepguard.specs import CalibrationError, GuardSpec, ResolvedBands, Signal

from .errors import GammaFitWarning

__all__ = [
    "MAX_EXTRAPOLATION",
    "MAX_QUANTILE_RATIO",
    "MAX_SMALL_SAMPLE_RATIO",
    "MIN_SAMPLES",
    "MIN_TAIL_COUNT",
    "WARN_KS_STATISTIC",
    "WARN_PVALUE",
    "GammaCalibration",
    "calibrate",
    "checked_theta",
    "resolve_bands",
]

#: Fewest nominal errors accepted for a fit.
MIN_SAMPLES = 20
#: Largest θ accepted, as a multiple of the largest nominal error.
MAX_EXTRAPOLATION = 10.0
#: Largest θ accepted, as a multiple of the empirical (1 − FAR) quantile of the errors ...
MAX_QUANTILE_RATIO = 3.0
#: ... where at least this many errors lie above that quantile (n · FAR).
MIN_TAIL_COUNT = 5
#: Largest θ accepted at FAR = MIN_TAIL_COUNT / n, as a multiple of the empirical quantile there,
#: where n · FAR < MIN_TAIL_COUNT (too few errors above the requested FAR's quantile).
MAX_SMALL_SAMPLE_RATIO = 5.0
#: A fit with a KS statistic above this and a p-value below :data:`WARN_PVALUE` warns.
WARN_KS_STATISTIC = 0.1
WARN_PVALUE = 1e-2


def checked_theta(far: float, theta: float, error_max: float, fit: str = "") -> float:
    """``theta`` (a fitted tail's θ at ``far``), refused when not finite or more than
    :data:`MAX_EXTRAPOLATION` times the largest nominal error ``error_max``; ``fit`` names the
    tail in the message (``"POT"``; empty: the Gamma).

    >>> checked_theta(0.01, 2.0, 1.0)
    2.0
    """
    head = f"{fit} θ" if fit else "θ"
    if not math.isfinite(theta):
        raise CalibrationError(
            f"{head} at FAR {far:g} is {theta}: the false-alarm rate is too small"
        )
    if theta > MAX_EXTRAPOLATION * error_max:
        raise CalibrationError(
            f"{head} at FAR {far:g} is {theta:.6g}, over {MAX_EXTRAPOLATION:g}× the largest "
            f"nominal error ({error_max:.6g}): the fit is extrapolated too far to trust"
        )
    return theta


def _theta(far: float, shape: float, loc: float, scale: float, error_max: float) -> float:
    """θ = ppf(1 − far), refused when not finite or far beyond the nominal errors."""
    return checked_theta(
        far, float(stats.gamma.ppf(1.0 - far, shape, loc=loc, scale=scale)), error_max
    )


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
        return _theta(far, self.shape, self.loc, self.scale, self.error_max)

    def far_of(self, error: float) -> float:
        """The expected false-alarm rate of threshold ``error`` (the fit's survival function)."""
        return float(stats.gamma.sf(error, self.shape, loc=self.loc, scale=self.scale))

    def resolve(self, bands: Signal | GuardSpec) -> ResolvedBands:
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
    non-finite or non-positive errors, a FAR outside (0, 1), or a degenerate fit (see the
    module doc); warns with :class:`GammaFitWarning` for a poor one.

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
    shape, loc, scale = _fit(arr)
    ks = stats.kstest(arr, "gamma", args=(shape, loc, scale))
    error_max = float(arr.max())
    thetas = tuple((float(f), _theta(float(f), shape, loc, scale, error_max)) for f in fars)
    for f, limit in _tail_checks(arr.size, fars).items():
        _check_tail(arr, f, _theta(f, shape, loc, scale, error_max), limit)
    _warn_if_poor(float(ks.statistic), float(ks.pvalue), arr.size)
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
        error_max=error_max,
    )


def _fit(arr: np.ndarray) -> tuple[float, float, float]:
    """``scipy.stats.gamma.fit`` with loc = 0; ``CalibrationError`` when it fails."""
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            shape, loc, scale = stats.gamma.fit(arr, floc=0)
    except (ValueError, FloatingPointError, OverflowError, RuntimeError) as exc:
        raise CalibrationError(f"Gamma fit failed: {exc}") from None
    if not (math.isfinite(shape) and math.isfinite(scale) and shape > 0 and scale > 0):
        raise CalibrationError(f"Gamma fit failed: shape={shape}, scale={scale}")
    return float(shape), float(loc), float(scale)


def _tail_checks(n: int, fars: Sequence[float]) -> dict[float, float]:
    """FAR → largest θ/quantile ratio of the tail checks of ``n`` errors (module doc): FAR 0.05
    and each requested FAR where n·FAR ≥ 5, else FAR 5/n with the looser small-sample ratio.

    >>> _tail_checks(200, [0.05, 0.01])
    {0.025: 5.0, 0.05: 3.0}
    >>> _tail_checks(50, [0.05])
    {0.1: 5.0}
    """
    checks: dict[float, float] = {}
    for f in sorted({0.05, *(float(x) for x in fars)}):
        at, limit = (
            (f, MAX_QUANTILE_RATIO)
            if n * f >= MIN_TAIL_COUNT
            else (MIN_TAIL_COUNT / n, MAX_SMALL_SAMPLE_RATIO)
        )
        checks[at] = min(limit, checks.get(at, limit))
    return dict(sorted(checks.items()))


def _check_tail(arr: np.ndarray, far: float, theta: float, limit: float) -> None:
    """Refuse θ over ``limit`` times the empirical (1 − far) quantile (module doc)."""
    quantile = float(np.quantile(arr, 1.0 - far))
    if theta > limit * quantile:
        few = (
            f" (n·FAR < {MIN_TAIL_COUNT} at the requested FAR, so checked at FAR "
            f"{MIN_TAIL_COUNT}/{arr.size} against {limit:g}×)"
            if limit == MAX_SMALL_SAMPLE_RATIO
            else ""
        )
        raise CalibrationError(
            f"θ at FAR {far:g} is {theta:.6g}, {theta / quantile:.3g}× the empirical quantile "
            f"of the {arr.size} nominal errors ({quantile:.6g}){few}: a few extreme errors "
            "inflate the Gamma's tail (an outlier in the calibration data?)"
        )


def _warn_if_poor(statistic: float, pvalue: float, n: int) -> None:
    """Warn about a poor fit by its Kolmogorov–Smirnov statistic (module doc)."""
    if statistic > WARN_KS_STATISTIC and pvalue < WARN_PVALUE:
        warnings.warn(
            f"the Gamma fits the {n} nominal errors poorly (KS statistic {statistic:.3f} > "
            f"{WARN_KS_STATISTIC}, p = {pvalue:.2g}): the false-alarm rates are approximate",
            GammaFitWarning,
            stacklevel=3,
        )


def resolve_bands(
    bands: Signal | GuardSpec | ResolvedBands, calibration: GammaCalibration | None = None
) -> ResolvedBands:
    """Cut points of a spec's bands; FAR-scaled bands need a calibration.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> resolve_bands(load_spec(shipped_spec_path("deepguard"))).cuts
    (0.05, 0.055, 0.059, 0.069)
    """
    if isinstance(bands, ResolvedBands):
        return bands
    if isinstance(bands, GuardSpec):
        from .monitor import frame_signal

        bands = frame_signal(bands)
    return bands.resolve(calibration.threshold if calibration is not None else None)
