"""What a campaign (``deepguard demo``, ``deepguard evaluate``) says while it runs: one line per
stage with its time, a bar over the scoring after the driving, and the Gamma-fit warnings of
the run summed up once, with what they mean for the figures.

The library warns on every poor Gamma fit (:class:`~deepguard.monitors.GammaFitWarning`); a
campaign fits dozens of calibrations, so :func:`gamma_fit_summary` collects those warnings
while the campaign runs (every other warning is shown as it comes) and prints one line at the
end.

>>> import sys, warnings
>>> from deepguard.monitors.errors import GammaFitWarning
>>> with gamma_fit_summary(out=sys.stdout):
...     for d in (0.12, 0.2):
...         warnings.warn(f"the Gamma fits the 500 nominal errors poorly (KS statistic {d:.3f} "
...                       "> 0.1, p = 1e-05): the false-alarm rates are approximate",
...                       GammaFitWarning)
... # doctest: +ELLIPSIS
note: 2 Gamma calibrations fit their nominal errors only roughly (KS statistic 0.120-0.200, ...
"""

from __future__ import annotations

import re
import sys
import time
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

_KS = re.compile(r"KS statistic ([0-9.]+)")


def fit_summary(messages: list[str]) -> str:
    """One line for the poor Gamma fits whose warning ``messages`` a run collected.

    >>> print(fit_summary(["the Gamma fits the 50 nominal errors poorly (KS statistic 0.150"
    ...                    " > 0.1, p = 0.001): the false-alarm rates are approximate"])[:72])
    note: 1 Gamma calibration fit its nominal errors only roughly (KS statis
    """
    n = len(messages)
    stats = sorted(float(m.group(1)) for text in messages if (m := _KS.search(text)))
    ks = ""
    if stats:
        low, high = stats[0], stats[-1]
        ks = f"KS statistic {low:.3f}" + (f"-{high:.3f}" if high != low else "") + ", "
    fits = "calibration fit its" if n == 1 else "calibrations fit their"
    return (
        f"note: {n} Gamma {fits} nominal errors only roughly ({ks}p < 0.01; GammaFitWarning). "
        "What it means for the figures: each cut point is still the fitted Gamma's "
        "θ(FAR) the spec asks for, but its false-alarm rate on nominal data is only "
        "approximately that FAR; every figure the report measures on the runs (Table 4's "
        "TPR and window FPR, Table 5, the survival rows) is measured, not assumed, and stands "
        "- read 'at FAR 0.05' as 'at the Gamma's θ for FAR 0.05'."
    )


@contextmanager
def gamma_fit_summary(out: Any = None) -> Iterator[list[str]]:
    """Collect the :class:`~deepguard.monitors.GammaFitWarning` messages raised inside (every
    one, not once per place), show every other warning as usual, and print
    :func:`fit_summary` to ``out`` (stderr) at the end when there was any."""
    from deepguard.monitors.errors import GammaFitWarning

    collected: list[str] = []
    show = warnings.showwarning

    def showwarning(message: Any, category: type[Warning], *args: Any, **kwargs: Any) -> None:
        if issubclass(category, GammaFitWarning):
            collected.append(str(message))
        else:
            show(message, category, *args, **kwargs)

    with warnings.catch_warnings():
        warnings.simplefilter("always", GammaFitWarning)
        warnings.showwarning = showwarning
        try:
            yield collected
        finally:
            if collected:
                print(fit_summary(collected), file=out or sys.stderr, flush=True)


class Stages:
    """Stage lines on stderr (when ``progress``): ``[2/4] driving 96 cells ...`` when a stage
    starts, ``[2/4] done in 63 s`` when it ends; the bars (tqdm) estimate the time left.

    >>> import io
    >>> out = io.StringIO()
    >>> stages = Stages(2, progress=True, out=out)
    >>> stages.start("artifacts", "cached after the first run")
    >>> stages.done()
    >>> print(out.getvalue().splitlines()[0])
    [1/2] artifacts: cached after the first run
    """

    def __init__(self, total: int, progress: bool, out: Any = None) -> None:
        self.total, self.progress, self.out = total, progress, out
        self.number = 0
        self._t0 = time.perf_counter()

    def _print(self, text: str) -> None:
        if self.progress:
            print(text, file=self.out or sys.stderr, flush=True)

    def start(self, name: str, what: str) -> None:
        """Announce the next stage: its name and what it does, with the time it takes."""
        self.number += 1
        self._t0 = time.perf_counter()
        self._print(f"[{self.number}/{self.total}] {name}: {what}")

    def done(self) -> None:
        """The current stage is over: its wall time."""
        self._print(f"[{self.number}/{self.total}] done in {time.perf_counter() - self._t0:.0f} s")

    def bar(self, total: int, desc: str) -> Any:
        """A tqdm bar over ``total`` units of the current stage (a no-op bar when quiet)."""
        from tqdm import tqdm

        return tqdm(total=total, desc=desc, disable=not self.progress)
