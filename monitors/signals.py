"""Named signals beside the autoencoder's novelty: one small online stage per quantity, wrapped
by :class:`SignalMonitor` into the ``Monitor`` API (``step(x) -> Verdict`` that never raises,
``reset``, ``score_batch``, ``fit_bands`` from nominal runs, ``save``/``load``).

A *stage* (rtamt's one small class per operator) has ``update(x) -> float`` (the score, higher
is worse, raises on unusable input), ``reset()``, ``raw`` (the signed quantity behind the last
score, e.g. the signed drift rate), ``kind`` and ``config()`` (its JSON-able parameters). The
vehicle-state stages live in :mod:`deepguard.monitors.vehicle`, the ADS-uncertainty stages in
:mod:`deepguard.monitors.uncertainty`. Calibration rule (the same :func:`calibrate` Gamma as the
autoencoder monitors, zero-inflated): see :func:`calibrate_signal` and ``docs/signals.md``.

>>> from deepguard.monitors.vehicle import CrossTrackError, VehicleReading
>>> mon = SignalMonitor(CrossTrackError(), name="drift")
>>> bands = mon.fit_bands([0.1 + 0.01 * (i % 13) for i in range(200)], far={"B1": 0.05})
>>> r = VehicleReading(cte=-2.0, heading_error=0.0, speed=10.0, steering=0.0, dt=0.02,
...                    lane_half_width=6.67)
>>> mon.step(r).zone, mon.step(r._replace(cte=float("nan"))).fault
(1, True)
"""

from __future__ import annotations

import importlib
import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any, Literal, NamedTuple, Protocol, runtime_checkable

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from deepguard.specs import CalibrationError, ResolvedBands, Signal, Verdict

from .errors import ArtifactError, SignalError, SignalInputError, one_line
from .signal_calibration import SignalCalibration, calibrate_bands

__all__ = [
    "SIGNAL_FILE",
    "STAGE_KINDS",
    "register_stage_kind",
    "SignalError",
    "SignalInputError",
    "SignalMeta",
    "SignalMonitor",
    "SignalScores",
    "SignalStage",
]

SIGNAL_FILE = "signal.json"
FORMAT = "deepguard-signal"
FORMAT_VERSION = 1
#: Every stage kind and the class that rebuilds it from its saved ``config()``.
STAGE_KINDS: dict[str, str] = {
    "cross_track_error": "vehicle:CrossTrackError",
    "drift_rate": "vehicle:DriftRate",
    "time_to_line_crossing": "vehicle:TimeToLineCrossing",
    "heading_error": "vehicle:HeadingError",
    "steering_oscillation": "vehicle:SteeringOscillation",
    "mc_dropout": "uncertainty:MCDropout",
    "ensemble": "uncertainty:DeepEnsemble",
    "reference_disagreement": "reference:ReferenceDisagreement",
    "risk": "risk:RiskSignal",
}


@runtime_checkable
class SignalStage(Protocol):
    """The online operator behind a signal (module doc)."""

    kind: str
    raw: float

    def update(self, x: Any) -> float: ...

    def reset(self) -> None: ...

    def config(self) -> dict[str, Any]: ...


def _band_spec(cuts: Any, far: Any, signal: Any) -> Signal:
    given = [v is not None for v in (cuts, far, signal)]
    if sum(given) != 1:
        raise CalibrationError("give exactly one of cuts= (absolute), far= (rates) or signal=")
    if signal is not None:
        if not isinstance(signal, Signal):
            raise CalibrationError(f"signal= must be a spec Signal, got {type(signal).__name__}")
        return signal
    scale = "error" if cuts is not None else "far"
    try:
        return Signal(scale=scale, cuts=dict(cuts if cuts is not None else far))
    except (ValidationError, TypeError, ValueError) as exc:
        why = one_line(exc) if isinstance(exc, ValidationError) else str(exc)
        raise CalibrationError(f"invalid {'cuts' if cuts is not None else 'far'}: {why}") from None


class SignalScores(NamedTuple):
    """Offline scores of an input sequence (:meth:`SignalMonitor.score_batch`), one per input:
    NaN ``scores``/``raw`` and the reason where ``step`` would fault; ``zones`` is -1 where
    there is no zone (a fault, or no bands fitted yet)."""

    scores: np.ndarray
    raw: np.ndarray
    zones: np.ndarray
    faults: np.ndarray
    reasons: tuple[str, ...]


def register_stage_kind(kind: str, where: str) -> None:
    """Let :meth:`SignalMonitor.load` rebuild the stages of ``kind`` (a stage class's
    ``kind``) from ``where``, ``"package.module:Class"``: a signal stage written outside
    :mod:`deepguard.monitors` (e.g. the highway testbed's time to collision) saves as every
    stage does and loads once registered. Registering a known kind again with another class is
    refused.

    >>> register_stage_kind("cross_track_error", "vehicle:CrossTrackError")  # as it is: fine
    >>> try:
    ...     register_stage_kind("cross_track_error", "mine:Other")
    ... except ValueError as exc:
    ...     print(exc)
    stage kind 'cross_track_error' is already vehicle:CrossTrackError, not mine:Other
    """
    known = STAGE_KINDS.get(kind)
    if known is not None and known != where:
        raise ValueError(f"stage kind {kind!r} is already {known}, not {where}")
    if ":" not in where:
        raise ValueError(f"{where!r}: name the class as 'package.module:Class'")
    STAGE_KINDS[kind] = where


class SignalMeta(BaseModel):
    """``signal.json``: the stage's kind and parameters, the bands and their calibration."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["deepguard-signal"] = FORMAT
    format_version: int = FORMAT_VERSION
    name: str
    kind: str
    stage: dict[str, Any]
    bands: ResolvedBands | None = None
    spec_signal: Signal | None = None
    calibration: SignalCalibration | None = None
    metadata_sha256: str = ""


class SignalMonitor:
    """A stage stepped into verdicts: ``step(x)`` → ``Verdict(zone, score, error=stage.raw)``.

    ``bands`` are resolved cut points, or come later from :meth:`fit_bands`; until then
    ``step`` gives a fault verdict (no zone is ever invented). ``name`` (default the stage's
    kind) is the signal name a v2 spec reads.
    """

    def __init__(
        self, stage: SignalStage, bands: ResolvedBands | None = None, *, name: str | None = None
    ) -> None:
        if not isinstance(stage, SignalStage):
            raise SignalError(f"not a signal stage: {type(stage).__name__}")
        self.stage = stage
        self.name = name or stage.kind
        self.bands = bands
        self.spec_signal: Signal | None = None
        self.calibration: SignalCalibration | None = None

    def reset(self) -> None:
        """Start a new run."""
        self.stage.reset()

    def _score(self, x: Any) -> tuple[float, float] | str:
        """(score, raw) of one input, or the reason it cannot be scored; never raises."""
        try:
            score = float(self.stage.update(x))
            if score - score != 0.0:
                return f"{self.name}: non-finite score ({score})"
            return score, float(self.stage.raw)
        except SignalInputError as exc:
            return f"{self.name}: {exc}"
        except Exception as exc:  # noqa: BLE001 - the control loop must never see an exception
            return f"{self.name} error: {type(exc).__name__}: {exc}"

    def step(self, x: Any) -> Verdict:
        """Score one input; never raises (unusable input and internal errors are faults)."""
        scored = self._score(x)
        if type(scored) is str:
            return Verdict.faulted(scored)
        score, raw = scored
        bands = self.bands
        if bands is None:
            return Verdict.faulted(f"{self.name}: no bands (call fit_bands or pass bands=)")
        try:
            return Verdict(zone=bands.zone_of(score), score=score, error=raw)
        except Exception as exc:  # noqa: BLE001
            return Verdict.faulted(f"{self.name} error: {type(exc).__name__}: {exc}")

    __call__ = step

    def score_batch(self, inputs: Sequence[Any]) -> SignalScores:
        """Step a time-ordered sequence from a fresh state (reset before and after): the same
        scores as ``step``, also before bands are fitted (``zones`` is -1 then)."""
        n = len(inputs)
        scores, raw = np.full(n, math.nan), np.full(n, math.nan)
        zones = np.full(n, -1, dtype=np.int64)
        reasons = [""] * n
        self.reset()
        try:
            for i, x in enumerate(inputs):
                scored = self._score(x)
                if type(scored) is str:
                    reasons[i] = scored
                    continue
                scores[i], raw[i] = scored
                if self.bands is not None:
                    zones[i] = self.bands.zone_of(scored[0])
        finally:
            self.reset()
        faults = np.array([bool(r) for r in reasons], dtype=bool)
        return SignalScores(scores, raw, zones, faults, tuple(reasons))

    def fit_bands(
        self,
        nominal_scores: Any,
        *,
        cuts: Mapping[str, float] | None = None,
        far: Mapping[str, float] | None = None,
        signal: Signal | None = None,
    ) -> ResolvedBands:
        """Bands from nominal runs: exactly one of ``cuts`` (band → absolute score, strictly
        increasing), ``far`` (band → false-alarm rate, strictly decreasing) or a v2 spec's
        ``signal``. FAR cuts are resolved by :func:`calibrate_signal`; returns the bands."""
        spec = _band_spec(cuts, far, signal)
        self.bands, self.calibration = calibrate_bands(nominal_scores, spec)
        self.spec_signal = spec
        return self.bands

    # ------------------------------------------------------------------ persistence
    def save(self, directory: str | os.PathLike[str]) -> Path:
        """Write ``signal.json`` (stage config, bands, calibration, ``metadata_sha256`` as in
        :mod:`deepguard.monitors.artifact`); uncertainty stages refer to the ADS weights by
        path and sha256. Returns the folder."""
        from .artifact import metadata_digest

        meta = SignalMeta(
            name=self.name,
            kind=self.stage.kind,
            stage=self.stage.config(),
            bands=self.bands,
            spec_signal=self.spec_signal,
            calibration=self.calibration,
        )
        raw = json.loads(meta.model_dump_json())
        raw["metadata_sha256"] = metadata_digest(raw)
        out = Path(directory)
        out.mkdir(parents=True, exist_ok=True)
        (out / SIGNAL_FILE).write_text(json.dumps(raw, indent=2) + "\n")
        return out

    @classmethod
    def load(cls, directory: str | os.PathLike[str], **resources: Any) -> SignalMonitor:
        """Load a saved signal, refusing an edited or invalid ``signal.json`` with
        ``ArtifactError``. ``resources`` are what JSON cannot hold: ``model=``/``models=`` and
        ``preprocess=`` for the uncertainty stages (their weights are checked by sha256).

        >>> SignalMonitor.load("/nonexistent")  # doctest: +IGNORE_EXCEPTION_DETAIL
        Traceback (most recent call last):
        ...
        deepguard.monitors.errors.ArtifactError: no signal.json in /nonexistent
        """
        meta = _read_meta(Path(directory) / SIGNAL_FILE)
        module, _, name = STAGE_KINDS[meta.kind].partition(":")  # a known kind (_read_meta)
        found = importlib.import_module(module if "." in module else f".{module}", __package__)
        stage_cls = getattr(found, name)
        try:
            stage = stage_cls.from_config(meta.stage, **resources)
        except _REBUILD_ERRORS as exc:
            why = f"cannot rebuild the {meta.kind} stage: {_rebuild_reason(exc)}"
            raise ArtifactError(f"{Path(directory) / SIGNAL_FILE}: {why}") from None
        mon = cls(stage, meta.bands, name=meta.name)
        mon.spec_signal, mon.calibration = meta.spec_signal, meta.calibration
        return mon

    def __repr__(self) -> str:
        cuts = None if self.bands is None else tuple(round(c, 6) for c in self.bands.cuts)
        return f"<SignalMonitor {self.name} ({self.stage.kind}) cuts={cuts}>"


#: What rebuilding a stage from a (re-signed) ``stage`` mapping may raise: a missing field
#: (``KeyError``), an empty ``weights`` list (``IndexError``), ``window: 2**70``
#: (``OverflowError``), a weights path with NUL or too long (``ValueError``/``OSError``), a
#: symbolic-link loop (``RuntimeError``), a value of the wrong type.
_REBUILD_ERRORS = (
    SignalError,
    TypeError,
    KeyError,
    IndexError,
    ValueError,
    OverflowError,
    OSError,
    RuntimeError,
    AttributeError,
)


def _rebuild_reason(exc: BaseException) -> str:
    """What is wrong with a saved stage, in words.

    >>> _rebuild_reason(KeyError("weights"))
    "the stage has no 'weights' field"
    >>> _rebuild_reason(IndexError("list index out of range"))
    'a list in the stage is empty or too short (list index out of range)'
    """
    if isinstance(exc, KeyError):
        return f"the stage has no {exc} field"
    if isinstance(exc, IndexError):
        return f"a list in the stage is empty or too short ({exc})"
    if isinstance(exc, OverflowError):
        return f"a number in the stage is too large ({exc})"
    if isinstance(exc, RuntimeError) and "loop" in str(exc).lower():
        return f"a weights path is a symbolic-link loop ({exc})"
    if isinstance(exc, (SignalError, TypeError)):
        return f"{exc!s:.300}"
    return f"{type(exc).__name__}: {exc!s:.300}"


def _read_meta(path: Path) -> SignalMeta:
    """Parse ``signal.json``, refusing an unhashed, edited or invalid one."""
    from .artifact import metadata_digest

    if not path.is_file():
        raise ArtifactError(f"no {SIGNAL_FILE} in {path.parent}")
    try:
        raw = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError, OSError, RecursionError) as exc:
        raise ArtifactError(f"{path}: invalid signal metadata: {exc!s:.300}") from None
    if not isinstance(raw, dict) or not raw.get("metadata_sha256"):
        raise ArtifactError(f"{path}: not a signal file with a metadata_sha256")
    if metadata_digest(raw) != raw["metadata_sha256"]:
        raise ArtifactError(f"{path}: metadata sha256 does not match: the file was edited")
    try:
        meta = SignalMeta.model_validate(raw)
    except ValidationError as exc:
        raise ArtifactError(f"{path}: invalid signal metadata: {one_line(exc)}") from None
    if meta.format_version != FORMAT_VERSION:
        raise ArtifactError(f"{path}: format version {meta.format_version}, expected 1")
    if meta.kind not in STAGE_KINDS:
        raise ArtifactError(
            f"{path}: unknown stage kind {meta.kind!r} ({', '.join(STAGE_KINDS)}; a stage of "
            "your own loads once register_stage_kind names its class)"
        )
    return meta
