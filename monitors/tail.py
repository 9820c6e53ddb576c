"""Low-FAR cut points where the data put them: a choice of tail model for θ(FAR).

:func:`calibrate`'s Gamma is the paper's rule, but where it fits poorly (its
:class:`GammaFitWarning`) its tail at FAR 0.001 need not be where the data's tail is. Two
opt-in alternatives, chosen by ``method`` in :func:`fit_tail`:

- ``"pot"``: peaks over threshold with a generalized Pareto tail (extreme-value theory; SPOT,
  Siffer et al., KDD 2017). The initial threshold u is the empirical ``u_quantile`` quantile
  of the scores (default :data:`POT_QUANTILE`, 0.9, so FAR 0.05 lies in the modelled tail);
  a GPD (``scipy.stats.genpareto``, loc 0) is fitted to the exceedances over u, and
  θ(far) = u + GPD⁻¹(1 − far/ζ), ζ the fraction of scores above u (SPOT's formula). Refused
  with fewer than :data:`MIN_EXCEEDANCES` (30) exceedances, far ≥ ζ (the cut lies below u:
  not the tail), a non-finite θ or one over :data:`MAX_EXTRAPOLATION` (10) times the largest
  score (as :func:`calibrate` refuses).
- ``"empirical"``: numpy's (linear) (1 − far) quantile, where n·far ≥
  :data:`MIN_EMPIRICAL_COUNT` (10) scores lie above it; else refused. The fit keeps the upper
  half of the sorted scores, so far ≤ 0.5.
- ``"gamma"``: exactly :func:`calibrate` (with its refusals and warning).
- ``"auto"``: the Gamma when it fits well, body and tail: it would not warn (KS D ≤ 0.1 or
  p ≥ 0.01), and at each requested FAR f, checked at f* = max(f, :data:`AUTO_CHECK_COUNT`/n)
  where f* ≤ :data:`AUTO_CHECK_MAX_FAR` (0.1, so n ≥ 300), the fraction of scores at or above
  its θ(f*) is within a factor :data:`AUTO_TAIL_RATIO` (1.5) of f* or not significantly off
  (binomial p ≥ 0.01: an effect size and a p-value, as the KS screen). Else POT where it
  places every requested cut, else the empirical quantile where it does, else the Gamma with
  its warning (or its refusal, naming why POT and empirical were refused too). The tail check
  is there because KS looks at the body: on 20,000 lognormal (σ = 1) scores the Gamma has
  D = 0.071 (no warning) yet its FAR-0.001 cut leaves 0.92 % of the scores above it.

>>> import numpy as np
>>> x = np.random.default_rng(0).lognormal(0.0, 1.0, size=20_000)
>>> fit = fit_tail(x, "pot", far=[0.01, 0.001])
>>> round(fit.threshold(0.001) / float(np.exp(3.0902)), 1)  # true lognormal quantile
1.0
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict
from scipy import stats

from deepguard.specs import CalibrationError

from .calibration import (
    MIN_SAMPLES,
    WARN_KS_STATISTIC,
    WARN_PVALUE,
    GammaCalibration,
    calibrate,
    checked_theta,
)
from .errors import GammaFitWarning

__all__ = [
    "AUTO_CHECK_COUNT",
    "AUTO_CHECK_MAX_FAR",
    "AUTO_TAIL_RATIO",
    "MIN_EMPIRICAL_COUNT",
    "MIN_EXCEEDANCES",
    "POT_QUANTILE",
    "EmpiricalTail",
    "PotTail",
    "TailFit",
    "TailMethod",
    "fit_tail",
]

TailMethod = Literal["gamma", "pot", "empirical"]
#: Default initial POT threshold u: this empirical quantile of the scores.
POT_QUANTILE = 0.9
#: Fewest exceedances over u a GPD is fitted to.
MIN_EXCEEDANCES = 30
#: Fewest scores above an empirical cut (n · far).
MIN_EMPIRICAL_COUNT = 10
#: Largest FAR an empirical fit supports: it keeps the upper half of the scores.
EMPIRICAL_MAX_FAR = 0.5
#: ``"auto"`` checks the Gamma's tail at FARs with at least this many scores above the cut ...
AUTO_CHECK_COUNT = 30
#: ... where that FAR is at most this (a tail: fewer scores leave the tail unchecked) ...
AUTO_CHECK_MAX_FAR = 0.1
#: ... and accepts it where the scores' fraction above its θ is within this factor of the FAR
#: (or not significantly off it: binomial p ≥ WARN_PVALUE).
AUTO_TAIL_RATIO = 1.5


def _check_far(far: float) -> float:
    if not (isinstance(far, (int, float)) and 0.0 < far < 1.0):
        raise CalibrationError(f"a false-alarm rate must lie in (0, 1), got {far!r}")
    return float(far)


class PotTail(BaseModel):
    """Peaks over threshold: u, the exceedances' GPD (shape ξ, scale σ) and ζ = P(score > u)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    u: float
    u_quantile: float
    n_exceed: int
    zeta: float
    xi: float
    sigma: float
    score_max: float

    def threshold(self, far: float) -> float:
        """θ = u + GPD⁻¹(1 − far/ζ) (SPOT); refused where far ≥ ζ or θ extrapolates too far."""
        far = _check_far(far)
        if far >= self.zeta:
            raise CalibrationError(
                f"POT: FAR {far:g} is not below ζ = {self.zeta:.4g}, the fraction of scores "
                f"over u = {self.u:.6g}: that cut lies below u, outside the modelled tail (use "
                "the empirical quantile, or a lower u_quantile)"
            )
        excess = float(stats.genpareto.ppf(1.0 - far / self.zeta, self.xi, 0.0, self.sigma))
        return checked_theta(far, self.u + excess, self.score_max, "POT")


class EmpiricalTail(BaseModel):
    """The empirical quantile: ``top``, the sorted scores from index ``start`` of ``n``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n: int
    start: int
    top: tuple[float, ...]

    def threshold(self, far: float) -> float:
        """numpy's linear (1 − far) quantile, refused where n·far < MIN_EMPIRICAL_COUNT."""
        far = _check_far(far)
        if self.n * far < MIN_EMPIRICAL_COUNT:
            raise CalibrationError(
                f"empirical: n·FAR = {self.n}·{far:g} = {self.n * far:.3g} < "
                f"{MIN_EMPIRICAL_COUNT} scores above the cut: too few nominal steps for an "
                f"empirical quantile at FAR {far:g} (needs n ≥ "
                f"{math.ceil(MIN_EMPIRICAL_COUNT / far)})"
            )
        if far > EMPIRICAL_MAX_FAR:
            raise CalibrationError(f"empirical: FAR {far:g} > {EMPIRICAL_MAX_FAR:g} is not a tail")
        h = (self.n - 1) * (1.0 - far)
        i = math.floor(h)
        lo = self.top[i - self.start]
        hi = self.top[min(i + 1 - self.start, len(self.top) - 1)]
        return float(lo + (h - i) * (hi - lo))


class TailFit(BaseModel):
    """Result of :func:`fit_tail`: the tail used (``method``), what was asked (``requested``)
    and why ``"auto"`` chose it (``reason``); ``threshold(far)`` stands where
    :meth:`GammaCalibration.threshold` stands. ``gamma`` is the Gamma fit when one was made
    (method ``"gamma"``, or ``"auto"``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    method: TailMethod
    requested: Literal["gamma", "pot", "empirical", "auto"]
    n: int
    score_max: float
    reason: str = ""
    gamma: GammaCalibration | None = None
    pot: PotTail | None = None
    empirical: EmpiricalTail | None = None

    def threshold(self, far: float) -> float:
        """θ at ``far`` of the tail used.

        >>> fit = fit_tail([0.01 * (1 + i % 97) for i in range(1000)], "empirical", far=0.01)
        >>> round(fit.threshold(0.01), 3)
        0.96
        """
        model = {"gamma": self.gamma, "pot": self.pot, "empirical": self.empirical}[self.method]
        if model is None:
            raise CalibrationError(f"this {self.method} tail fit has no {self.method} model")
        return model.threshold(far)


def _clean(scores: Sequence[float] | np.ndarray) -> np.ndarray:
    try:
        arr = np.asarray(scores, dtype=np.float64).ravel()
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"scores must be numbers: {exc}") from None
    if arr.size < MIN_SAMPLES:
        raise CalibrationError(f"need at least {MIN_SAMPLES} nominal scores, got {arr.size}")
    bad = ~np.isfinite(arr)
    if bad.any():
        raise CalibrationError(f"{int(bad.sum())} of {arr.size} scores are not finite (NaN/inf)")
    if np.ptp(arr) == 0:
        raise CalibrationError("all scores are identical: no tail to fit")
    return arr


def _pot(arr: np.ndarray, u_quantile: float) -> PotTail:
    if not 0.0 < u_quantile < 1.0:
        raise CalibrationError(f"u_quantile must lie in (0, 1), got {u_quantile!r}")
    u = float(np.quantile(arr, u_quantile))
    excess = arr[arr > u] - u
    if excess.size < MIN_EXCEEDANCES:
        raise CalibrationError(
            f"POT: {excess.size} of {arr.size} scores exceed u = {u:.6g} (the {u_quantile:g} "
            f"quantile); a GPD needs at least {MIN_EXCEEDANCES} exceedances (about "
            f"{math.ceil(MIN_EXCEEDANCES / (1 - u_quantile))} scores)"
        )
    try:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            xi, _, sigma = stats.genpareto.fit(excess, floc=0)
    except (ValueError, FloatingPointError, OverflowError, RuntimeError) as exc:
        raise CalibrationError(f"POT: GPD fit failed: {exc}") from None
    if not (math.isfinite(xi) and math.isfinite(sigma) and sigma > 0):
        raise CalibrationError(f"POT: GPD fit failed: ξ={xi}, σ={sigma}")
    return PotTail(
        u=u,
        u_quantile=float(u_quantile),
        n_exceed=int(excess.size),
        zeta=excess.size / arr.size,
        xi=float(xi),
        sigma=float(sigma),
        score_max=float(arr.max()),
    )


def _empirical(arr: np.ndarray) -> EmpiricalTail:
    ordered = np.sort(arr)
    start = math.floor((arr.size - 1) * (1.0 - EMPIRICAL_MAX_FAR))
    return EmpiricalTail(n=int(arr.size), start=start, top=tuple(map(float, ordered[start:])))


def _placed(model: PotTail | EmpiricalTail, fars: Sequence[float]) -> None:
    for f in fars:
        model.threshold(f)


def _gamma_misfit(arr: np.ndarray, cal: GammaCalibration, fars: Sequence[float]) -> str:
    """Why ``"auto"`` rejects the Gamma (module doc), or ``""``."""
    if cal.ks_statistic > WARN_KS_STATISTIC and cal.ks_pvalue < WARN_PVALUE:
        return f"the Gamma fits poorly (KS D = {cal.ks_statistic:.3f}, p = {cal.ks_pvalue:.2g})"
    for f in sorted({max(f, AUTO_CHECK_COUNT / arr.size) for f in fars}):
        if f > AUTO_CHECK_MAX_FAR:
            continue
        count = int(np.sum(arr >= cal.threshold(f)))
        seen = count / arr.size
        off = not f / AUTO_TAIL_RATIO <= seen <= f * AUTO_TAIL_RATIO
        if off and stats.binomtest(count, arr.size, f).pvalue < WARN_PVALUE:
            return (
                f"the Gamma's tail is off (KS D = {cal.ks_statistic:.3f}, but its cut at FAR "
                f"{f:.3g} leaves {seen:.3g} of the scores above it)"
            )
    return ""


def fit_tail(
    scores: Sequence[float] | np.ndarray,
    method: Literal["gamma", "pot", "empirical", "auto"] = "gamma",
    far: float | Sequence[float] = 0.05,
    *,
    u_quantile: float = POT_QUANTILE,
) -> TailFit:
    """Fit the tail ``method`` (module doc) to nominal ``scores``; every FAR in ``far`` must be
    placed (else ``CalibrationError``), other FARs are refused or placed by ``threshold``.

    >>> import numpy as np
    >>> x = np.random.default_rng(1).gamma(3.0, 0.02, size=2000)
    >>> fit_tail(x, "auto", far=[0.01]).method  # Gamma data: the Gamma fits
    'gamma'
    >>> fit_tail(np.exp(x * 40), "auto", far=[0.01]).method  # far from a Gamma: POT
    'pot'
    """
    arr = _clean(scores)
    fars = tuple(_check_far(f) for f in ((far,) if isinstance(far, (int, float)) else far))
    if not fars:
        raise CalibrationError("give at least one false-alarm rate")
    summary = {"requested": method, "n": int(arr.size), "score_max": float(arr.max())}
    if method == "gamma":
        return TailFit(method="gamma", gamma=calibrate(arr, far=fars), **summary)
    if method in ("pot", "empirical"):
        model = _pot(arr, u_quantile) if method == "pot" else _empirical(arr)
        _placed(model, fars)
        return TailFit(method=method, **{method: model}, **summary)  # type: ignore[arg-type]
    if method != "auto":
        raise CalibrationError(f"unknown tail method {method!r}: gamma, pot, empirical or auto")
    return _auto(arr, fars, u_quantile, summary)


def _auto(
    arr: np.ndarray, fars: tuple[float, ...], u_quantile: float, summary: dict[str, object]
) -> TailFit:
    """The ``"auto"`` rule of the module doc."""
    gamma: GammaCalibration | None = None
    why: list[str] = []
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", GammaFitWarning)
            gamma = calibrate(arr, far=fars)
    except CalibrationError as exc:
        why.append(f"Gamma refused ({exc})")
    if gamma is not None:
        misfit = _gamma_misfit(arr, gamma, fars)
        if not misfit:
            return TailFit(method="gamma", gamma=gamma, reason="the Gamma fits well", **summary)
        why.append(misfit)
    for name in ("pot", "empirical"):
        try:
            model = _pot(arr, u_quantile) if name == "pot" else _empirical(arr)
            _placed(model, fars)
        except CalibrationError as exc:
            why.append(str(exc))
            continue
        return TailFit(
            method=name,  # type: ignore[arg-type]
            gamma=gamma,
            reason="; ".join(why),
            **{name: model},  # type: ignore[arg-type]
            **summary,
        )
    if gamma is None:
        raise CalibrationError("auto tail: " + "; ".join(why))
    warnings.warn(
        f"on the {arr.size} nominal scores {why[0]} and neither POT nor the empirical quantile "
        f"could place the cuts ({'; '.join(why[1:])}): the Gamma's false-alarm rates are "
        "approximate",
        GammaFitWarning,
        stacklevel=3,
    )
    return TailFit(method="gamma", gamma=gamma, reason="; ".join(why), **summary)
