"""Score filters stepped once per frame: the AR(m) forecaster of paper eq. 7 and baselines.

Every filter has ``update(x) -> float`` (feed one raw error, get the filtered score) and
``reset()``, like rtamt's online operators. :class:`ARFilter` is fitted with statsmodels
(``AutoReg`` with the order chosen by ``ar_select_order``) and then runs as a plain O(m)
recursion giving the h-step-ahead forecast.

>>> import numpy as np
>>> rng = np.random.default_rng(0)
>>> e = np.empty(400); e[0] = 0.03
>>> for t in range(1, 400): e[t] = 0.01 + 0.6 * e[t - 1] + 0.002 * rng.standard_normal()
>>> f = ARFilter.fit(e, maxlag=5, horizon=2, mode="max")
>>> s = [f.update(x) for x in e[:10]]
>>> f.reset(); f.forecast is None
True
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from deepguard.specs import CalibrationError

__all__ = [
    "ARFilter",
    "FilterMeta",
    "NoFilter",
    "ScoreFilter",
    "WindowMax",
    "filter_from_meta",
    "make_filter",
]

Mode = Literal["forecast", "max"]


class FilterMeta(BaseModel):
    """Serialisable description of a filter (stored in a monitor's metadata)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: Literal["none", "window_max", "ar"]
    window: int = Field(default=1, ge=1)
    const: float = 0.0
    coefs: tuple[float, ...] = ()
    horizon: int = Field(default=1, ge=1)
    mode: Mode = "max"
    ic: str = ""
    maxlag: int = 0
    nobs: int = 0
    sigma2: float = 0.0


class ScoreFilter(Protocol):
    """What the :class:`~deepguard.monitors.Monitor` needs from a filter."""

    def update(self, x: float) -> float: ...

    def reset(self) -> None: ...

    def meta(self) -> FilterMeta: ...


class NoFilter:
    """The identity: the filtered score is the raw error.

    >>> NoFilter().update(0.5)
    0.5
    """

    def update(self, x: float) -> float:
        """Return ``x`` unchanged."""
        return float(x)

    def reset(self) -> None:
        """Nothing to forget."""

    def meta(self) -> FilterMeta:
        """Serialisable description."""
        return FilterMeta(kind="none")


class WindowMax:
    """SelfOracle's "time-series analysis": the maximum of the last ``window`` raw errors.

    >>> f = WindowMax(3)
    >>> [f.update(x) for x in (1.0, 3.0, 2.0, 1.0, 1.0)]
    [1.0, 3.0, 3.0, 3.0, 2.0]
    """

    def __init__(self, window: int = 5) -> None:
        if window < 1:
            raise ValueError("window must be >= 1")
        self.window = int(window)
        self._buf: deque[float] = deque(maxlen=self.window)

    def update(self, x: float) -> float:
        """Feed one error, return the window maximum."""
        self._buf.append(float(x))
        return max(self._buf)

    def reset(self) -> None:
        """Forget the window."""
        self._buf.clear()

    def meta(self) -> FilterMeta:
        """Serialisable description."""
        return FilterMeta(kind="window_max", window=self.window)


class ARFilter:
    """Online AR(m) forecaster: ``x̂_{t+h} = c + Σ φ_i x_{t+h-i}`` (paper eq. 7).

    ``coefs[i-1]`` is φ_i (zero for lags not selected). ``update(x)`` appends the newest error
    and returns the filtered score: the h-step-ahead forecast (``mode="forecast"``) or
    ``max(x, forecast)`` (``mode="max"``). Until ``m`` errors have been seen there is no
    forecast and the score is ``x`` itself. Each update costs O(m·h).

    >>> f = ARFilter(const=0.0, coefs=(0.5,), horizon=1, mode="forecast")
    >>> f.update(2.0), f.update(4.0)
    (1.0, 2.0)
    """

    def __init__(
        self,
        const: float,
        coefs: Sequence[float],
        horizon: int = 1,
        mode: Mode = "max",
        *,
        info: dict[str, float | int | str] | None = None,
    ) -> None:
        if horizon < 1:
            raise ValueError("horizon must be >= 1")
        if mode not in ("forecast", "max"):
            raise ValueError(f"mode must be 'forecast' or 'max', got {mode!r}")
        self.const = float(const)
        self.coefs = tuple(float(c) for c in coefs)
        self.order = len(self.coefs)
        self.horizon = int(horizon)
        self.mode: Mode = mode
        self.info = dict(info or {})
        self._hist: deque[float] = deque(maxlen=max(self.order, 1))
        self.forecast: float | None = None

    @classmethod
    def fit(
        cls,
        errors: Sequence[float] | np.ndarray,
        *,
        maxlag: int = 10,
        ic: Literal["aic", "bic", "hqic"] = "bic",
        horizon: int = 1,
        mode: Mode = "max",
        min_order: int = 1,
    ) -> ARFilter:
        """Fit AR(m) on a nominal error series; m chosen by ``ar_select_order`` (``ic``).

        If the criterion picks fewer than ``min_order`` lags, ``min_order`` is used (an AR(0)
        forecast is a constant and anticipates nothing).

        >>> import numpy as np
        >>> x = np.random.default_rng(2).gamma(4.0, 0.01, 300)
        >>> ARFilter.fit(x, maxlag=4).order >= 1
        True
        """
        from statsmodels.tsa.ar_model import AutoReg, ar_select_order

        y = np.asarray(errors, dtype=np.float64).ravel()
        if not np.isfinite(y).all():
            raise CalibrationError("the AR filter needs a finite error series")
        maxlag = int(min(maxlag, max(1, y.size // 4)))
        if y.size < 4 * max(maxlag, min_order) or y.size < 20:
            raise CalibrationError(
                f"need at least 20 and 4×maxlag errors to fit an AR model, got {y.size}"
            )
        sel = ar_select_order(y, maxlag=maxlag, ic=ic, trend="c")
        lags = list(sel.ar_lags or [])
        if len(lags) < min_order:
            lags = list(range(1, min_order + 1))
        res = AutoReg(y, lags=lags, trend="c").fit()
        return cls.from_results(res, horizon=horizon, mode=mode, ic=ic, maxlag=maxlag)

    @classmethod
    def from_results(
        cls, res: object, *, horizon: int = 1, mode: Mode = "max", ic: str = "", maxlag: int = 0
    ) -> ARFilter:
        """Build the online filter from a fitted statsmodels ``AutoRegResults`` (trend "c")."""
        params = np.asarray(res.params, dtype=np.float64)  # type: ignore[attr-defined]
        lags = list(res.model.ar_lags or [])  # type: ignore[attr-defined]
        coefs = np.zeros(max(lags) if lags else 0)
        for lag, phi in zip(lags, params[1:]):
            coefs[lag - 1] = phi
        info = {
            "ic": ic,
            "maxlag": maxlag,
            "nobs": int(res.nobs),  # type: ignore[attr-defined]
            "sigma2": float(res.sigma2),  # type: ignore[attr-defined]
        }
        return cls(float(params[0]), coefs.tolist(), horizon, mode, info=info)

    def _predict(self) -> float:
        # Extend the last m observations by h forecasts, reading φ_i against x_{t+1-i}.
        m, coefs = self.order, self.coefs
        hist = list(self._hist)
        for _ in range(self.horizon):
            acc = self.const
            for i in range(m):
                acc += coefs[i] * hist[-1 - i]
            hist.append(acc)
        return hist[-1]

    def update(self, x: float) -> float:
        """Feed the newest error ``x``; return the filtered score (see class doc)."""
        x = float(x)
        if self.order == 0:
            self.forecast = self.const
        else:
            self._hist.append(x)
            self.forecast = self._predict() if len(self._hist) == self.order else None
        if self.forecast is None:
            return x
        if self.mode == "max":
            return max(x, self.forecast)
        return self.forecast

    def reset(self) -> None:
        """Forget the history (start of a new run)."""
        self._hist.clear()
        self.forecast = None

    def meta(self) -> FilterMeta:
        """Serialisable description (coefficients, horizon, mode, fit info)."""
        return FilterMeta(
            kind="ar",
            const=self.const,
            coefs=self.coefs,
            horizon=self.horizon,
            mode=self.mode,
            ic=str(self.info.get("ic", "")),
            maxlag=int(self.info.get("maxlag", 0)),
            nobs=int(self.info.get("nobs", 0)),
            sigma2=float(self.info.get("sigma2", 0.0)),
        )


def filter_series(flt: ScoreFilter, errors: Sequence[float] | np.ndarray) -> np.ndarray:
    """Run ``flt`` over a whole time-ordered error series from a fresh state (reset before and
    after): the offline twin of stepping it online.

    >>> filter_series(WindowMax(2), [1.0, 3.0, 2.0, 0.5]).tolist()
    [1.0, 3.0, 3.0, 2.0]
    """
    flt.reset()
    out = np.array([flt.update(float(e)) for e in errors], dtype=np.float64)
    flt.reset()
    return out


def filter_from_meta(meta: FilterMeta) -> ScoreFilter:
    """Rebuild a filter from its metadata.

    >>> filter_from_meta(WindowMax(4).meta()).window
    4
    """
    if meta.kind == "none":
        return NoFilter()
    if meta.kind == "window_max":
        return WindowMax(meta.window)
    info = {"ic": meta.ic, "maxlag": meta.maxlag, "nobs": meta.nobs, "sigma2": meta.sigma2}
    return ARFilter(meta.const, meta.coefs, meta.horizon, meta.mode, info=info)


def make_filter(
    kind: Literal["none", "window_max", "ar"],
    errors: Sequence[float] | np.ndarray | None = None,
    **options: object,
) -> ScoreFilter:
    """Create a filter by name; ``"ar"`` is fitted on the nominal ``errors``.

    >>> make_filter("window_max", window=3).window
    3
    """
    if kind == "none":
        return NoFilter()
    if kind == "window_max":
        return WindowMax(int(options.get("window", 5)))  # type: ignore[call-overload]
    if kind == "ar":
        if errors is None:
            raise CalibrationError("an AR filter is fitted on nominal errors: pass errors=")
        return ARFilter.fit(errors, **options)  # type: ignore[arg-type]
    raise ValueError(f"unknown filter {kind!r}; known: none, window_max, ar")
