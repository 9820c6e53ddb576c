"""How well a tail model places low-FAR cuts: :func:`tail_report` fits each method of
:func:`~deepguard.monitors.tail.fit_tail` on training scores (through
:func:`~deepguard.monitors.calibrate_signal`, zero-inflated as the signal monitors calibrate)
and measures the false-alarm rate of each cut on held-out scores.

>>> import numpy as np
>>> rng = np.random.default_rng(2)
>>> rep = tail_report(rng.gamma(3.0, 1.0, 5000), rng.gamma(3.0, 1.0, 5000), [0.05], ["gamma"])
>>> rep.rows[0].used, abs(rep.rows[0].held_out_far - 0.05) < 0.01
('gamma', True)
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict

from deepguard.specs import CalibrationError

from .calibration import calibrate
from .errors import GammaFitWarning
from .signal_calibration import as_scores, calibrate_signal

__all__ = ["TailReport", "TailRow", "tail_report"]


class TailRow(BaseModel):
    """One method at one FAR in a :class:`TailReport`: the cut fitted on the training scores
    (``None`` where refused, with the reason), the tail used (``"auto"``'s choice) and the
    fraction of held-out scores at or above the cut."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    method: str
    far: float
    used: str = ""
    cut: float | None = None
    refused: str = ""
    train_quantile: float
    held_out_far: float | None = None
    held_out_alarms: int | None = None


class TailReport(BaseModel):
    """Result of :func:`tail_report`; ``table()`` renders it in Markdown."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_train: int
    n_held_out: int
    positive_fraction: float
    gamma_ks: float | None = None
    rows: tuple[TailRow, ...]

    def table(self) -> str:
        """Markdown: FAR, method, tail used, cut, empirical quantile, held-out FAR (alarms)."""
        lines = [
            "| FAR | method | used | cut | train quantile | held-out FAR (alarms) |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            cut = "refused" if r.cut is None else f"{r.cut:.4g}"
            held = "" if r.held_out_far is None else f"{r.held_out_far:.4f} ({r.held_out_alarms})"
            lines.append(
                f"| {r.far:g} | {r.method} | {r.used} | {cut} | {r.train_quantile:.4g} | {held} |"
            )
        return "\n".join(lines)


def tail_report(
    train_scores: Sequence[float] | np.ndarray,
    held_out_scores: Sequence[float] | np.ndarray,
    fars: Sequence[float],
    methods: Sequence[str] = ("gamma", "pot", "empirical", "auto"),
) -> TailReport:
    """Per method and FAR: the cut :func:`~deepguard.monitors.calibrate_signal` fits on
    ``train_scores`` with that tail (zero-inflated: the tail of the positive scores at
    far / q; the plain fit when no score is 0), the empirical (1 − FAR) quantile of the
    training scores, and the FAR measured on ``held_out_scores`` (the fraction at or above
    the cut). Refusals are rows with ``cut=None`` and the reason; Gamma warnings are silenced
    (``gamma_ks`` is the Gamma's KS statistic on the positive training scores).

    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> rep = tail_report(rng.lognormal(size=20_000), rng.lognormal(size=20_000), [0.01])
    >>> [(r.used, round(r.held_out_far, 2)) for r in rep.rows]  # gamma, pot, empirical, auto
    [('gamma', 0.03), ('pot', 0.01), ('empirical', 0.01), ('pot', 0.01)]
    """
    train, held = as_scores(train_scores), as_scores(held_out_scores)
    positive = train[train > 0]
    rows: list[TailRow] = []
    gamma_ks: float | None = None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", GammaFitWarning)
        try:
            gamma_ks = calibrate(positive, 0.05).ks_statistic
        except CalibrationError:
            pass
        for far in fars:
            quantile = float(np.quantile(train, 1.0 - far)) if train.size else math.nan
            for method in methods:
                row = {"method": method, "far": float(far), "train_quantile": quantile}
                try:
                    cal = calibrate_signal(train, [far], tail=method)  # type: ignore[arg-type]
                    cut = cal.threshold(far)
                except CalibrationError as exc:
                    rows.append(TailRow(refused=str(exc), **row))
                    continue
                alarms = int(np.sum(held >= cut))
                rows.append(
                    TailRow(
                        used=cal.tail,
                        cut=cut,
                        held_out_far=alarms / held.size if held.size else None,
                        held_out_alarms=alarms,
                        **row,
                    )
                )
    return TailReport(
        n_train=int(train.size),
        n_held_out=int(held.size),
        positive_fraction=positive.size / train.size if train.size else 0.0,
        gamma_ks=gamma_ks,
        rows=tuple(rows),
    )
