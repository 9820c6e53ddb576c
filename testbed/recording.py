"""Per-run recording: a CSV log per frame (SelfOracle/ThirdEye field names) and frames (npz).

>>> import tempfile, pathlib
>>> d = pathlib.Path(tempfile.mkdtemp())
>>> with RunRecorder(d / "run.csv", model="dave2", track=3) as rec:
...     rec.write(frameId=0, steering=0.1, speed=12.0, cte=0.2)
>>> (d / "run.csv").read_text().splitlines()[0].split(",")[:4]
['frameId', 'model', 'detector', 'threshold']
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

#: Columns of a run log, in order.
FIELDS: tuple[str, ...] = (
    "frameId",
    "model",
    "detector",
    "threshold",
    "track",
    "lap",
    "anomaly",
    "intensity",
    "loss",
    "score",
    "band",
    "steering",
    "throttle",
    "brake",
    "speed",
    "cte",
    "heading_error",
    "wheels_off",
    "crashed",
    "misbehaviour",
    "violated",
    "restart",
    "level",
    "state",
    "mode",
    "warning",
    "handover",
    "intervened",
    "edited_steering",
    "edited_throttle",
    "edited_brake",
    "driver",
)


def signal_columns(names: tuple[str, ...]) -> tuple[str, ...]:
    """The per-signal columns a multi-signal guard's run log has after :data:`FIELDS`.

    >>> signal_columns(("novelty", "cte"))
    ('score_novelty', 'band_novelty', 'score_cte', 'band_cte')
    """
    return tuple(c for name in names for c in (f"score_{name}", f"band_{name}"))


def _is_signal_column(column: str) -> bool:
    return column.startswith(("score_", "band_")) and len(column) > len("band_")


def _signal_score(verdict: Any) -> float:
    """A signal's score: a verdict's ``score``, a raw score itself; NaN otherwise."""
    if isinstance(verdict, (int, float)) and not isinstance(verdict, bool):
        return float(verdict)
    try:
        return float(getattr(verdict, "score", float("nan")))
    except (TypeError, ValueError):
        return float("nan")


def signal_cells(names: tuple[str, ...], g: Any) -> dict[str, Any]:
    """Every signal's score and band of one guarded step, for the log's per-signal columns
    (:func:`signal_columns`); NaN and ``""`` for an unguarded step, the score NaN where a
    signal faulted (its band is then the fail-safe's).

    >>> from types import SimpleNamespace as NS
    >>> g = NS(verdict={"novelty": 0.02, "cte": NS(score=0.4)},
    ...        decision=NS(band="novelty=N cte=B1"))
    >>> signal_cells(("novelty", "cte"), g)
    {'score_novelty': 0.02, 'band_novelty': 'N', 'score_cte': 0.4, 'band_cte': 'B1'}
    """
    verdicts = g.verdict if g is not None and isinstance(g.verdict, Mapping) else {}
    label = "" if g is None else str(g.decision.band)
    bands = dict(part.split("=", 1) for part in label.split() if "=" in part)
    cells: dict[str, Any] = {}
    for name in names:
        cells[f"score_{name}"] = _signal_score(verdicts.get(name))
        cells[f"band_{name}"] = bands.get(name, "")
    return cells


class RunRecorder:
    """Writes one CSV row per frame; optionally keeps the frames for an npz next to it.

    Unset fields take the run's constants (``model``, ``detector``, ...) or are left empty.
    ``signals``: the signals of a multi-signal guard, whose scores and bands get columns of
    their own after :data:`FIELDS` (:func:`signal_columns`).
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        *,
        save_frames: bool = False,
        signals: tuple[str, ...] = (),
        **constants: Any,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        unknown = set(constants) - set(FIELDS)
        if unknown:
            raise ValueError(f"unknown log fields {sorted(unknown)}")
        self.constants = constants
        self.save_frames = save_frames
        self._frames: list[np.ndarray] = []
        self._ids: list[int] = []
        self._fh = self.path.open("w", newline="")
        self.signals = tuple(signals)
        self.columns = (*FIELDS, *signal_columns(self.signals))
        self._writer = csv.DictWriter(self._fh, fieldnames=self.columns, extrasaction="raise")
        self._writer.writeheader()
        self.rows = 0

    def write(self, frame: np.ndarray | None = None, **fields: Any) -> None:
        """Append one row (and the frame when ``save_frames``)."""
        row = {**self.constants, **fields}
        for k, v in row.items():
            if isinstance(v, float) and not math.isnan(v):
                row[k] = f"{v:.6g}"
            elif isinstance(v, (bool, np.bool_)):
                row[k] = int(v)
        self._writer.writerow(row)
        self.rows += 1
        if self.save_frames and frame is not None:
            self._frames.append(np.asarray(frame, dtype=np.uint8))
            self._ids.append(int(fields.get("frameId", self.rows - 1)))

    @property
    def frames_path(self) -> Path:
        """Where the frames go (``<log>.frames.npz``)."""
        return self.path.with_suffix(".frames.npz")

    def close(self) -> None:
        """Flush the CSV and write the frames."""
        if self._fh.closed:
            return
        self._fh.close()
        if self.save_frames and self._frames:
            np.savez_compressed(
                self.frames_path, frames=np.stack(self._frames), frameId=np.asarray(self._ids)
            )

    def __enter__(self) -> RunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_log(path: str | os.PathLike[str]) -> list[dict[str, str]]:
    """Rows of a run log as dicts of strings (:func:`read_run` for analysis)."""
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def read_run(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The columns of a run log (:data:`FIELDS`, the writer's, then a multi-signal guard's
    per-signal columns) as numpy arrays, types inferred.

    Raises :class:`~deepguard.testbed.errors.TestbedError` when the file's header is not
    :data:`FIELDS` and per-signal columns (a log of another version, or not a run log).

    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with RunRecorder(d / "run.csv", model="dave2", track=3) as rec:
    ...     rec.write(frameId=0, speed=12.5, misbehaviour=False)
    >>> run = read_run(d / "run.csv")
    >>> run["speed"].tolist(), run["misbehaviour"].tolist(), len(run) == len(FIELDS)
    ([12.5], [0], True)
    """
    import pandas as pd

    from .errors import TestbedError

    frame = pd.read_csv(path, dtype={c: str for c in _band_columns(path)})
    columns = tuple(frame.columns)
    if columns[: len(FIELDS)] != FIELDS or not all(map(_is_signal_column, columns[len(FIELDS) :])):
        raise TestbedError(f"{path} is not a run log of this version (columns differ from FIELDS)")
    return {c: frame[c].to_numpy() for c in frame.columns}


def _band_columns(path: str | os.PathLike[str]) -> list[str]:
    """The per-signal band columns of a log (read as text: a band named ``N`` is no NaN)."""
    with Path(path).open(newline="") as fh:
        header = next(csv.reader(fh), [])
    return [c for c in header[len(FIELDS) :] if c.startswith("band_")]
