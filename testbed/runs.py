"""Driving a campaign's cells into its :class:`~.cells.CellStore`. A driving cell
(:class:`DriveCell`: ADS, guarding detector or none, anomaly, track) is one run of
:attr:`CampaignConfig.runs <.config.CampaignConfig.runs>`, recorded to ``<cell>/run.csv`` (and
its frames); :func:`campaign_cells` lists them all, and a :class:`CellRunner` drives them with
one process's artifacts (the executors of :mod:`.executors` hand them out). The raw per-frame
errors of a detector on a recorded run are cells too (:func:`errors_cell`). A cell already done
is read back, not redone.

>>> from deepguard.testbed.config import AnomalySetting
>>> run_key("unguarded/dave2", AnomalySetting(kind="fog"), 1000)
'unguarded/dave2/fog@1/track1000'
"""

from __future__ import annotations

import zipfile
import zlib
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .cells import CellStore
from .config import AnomalySetting, CampaignConfig
from .errors import TestbedError
from .recording import read_run


class RecordedRun(NamedTuple):
    """One run of a run set: its anomaly (None: nominal), its track and its cell."""

    setting: AnomalySetting | None
    track: int
    key: str


def run_key(prefix: str, setting: AnomalySetting | None, track: int) -> str:
    """The cell of the run on ``track`` under ``setting`` in the run set ``prefix``."""
    return f"{prefix}/{setting.label if setting else 'nominal'}/track{track}"


def run_set(cfg: CampaignConfig, prefix: str) -> list[RecordedRun]:
    """The runs of ``cfg.runs`` under ``prefix`` (``unguarded/<ads>``,
    ``guarded/<ads>/<guard>/<detector>``), in order.

    >>> from deepguard.testbed.config import quick_demo_config
    >>> [r.key for r in run_set(quick_demo_config(), "unguarded/dave2")]
    ['unguarded/dave2/nominal/track1000', 'unguarded/dave2/fog@1/track1000']
    """
    return [RecordedRun(s, track, run_key(prefix, s, track)) for s, track in cfg.runs]


class DriveCell(NamedTuple):
    """One driving cell of a campaign, the unit of work of its executors: the ADS, the
    detector whose monitor guards the run (``""``: unguarded), the anomaly (None: nominal), the
    track and the guard (its spec's name).

    >>> DriveCell("dave2", "vae", None, 1000, "deepguard-aware").key
    'guarded/dave2/deepguard-aware/vae/nominal/track1000'
    """

    ads: str
    detector: str
    setting: AnomalySetting | None
    track: int
    guard: str = ""

    @property
    def prefix(self) -> str:
        """The run set of the cell."""
        return (
            guarded_prefix(self.ads, self.guard, self.detector)
            if self.detector
            else (f"unguarded/{self.ads}")
        )

    @property
    def key(self) -> str:
        """The cell's key in the store."""
        return run_key(self.prefix, self.setting, self.track)

    @property
    def run(self) -> RecordedRun:
        """The cell as a run of its run set."""
        return RecordedRun(self.setting, self.track, self.key)


def guarded_prefix(ads: str, guard: str, detector: str) -> str:
    """The run set of ``ads`` guarded by ``guard`` (a spec name) with ``detector``'s monitor.

    >>> guarded_prefix("dave2", "deepguard-calibrated", "vae")
    'guarded/dave2/deepguard-calibrated/vae'
    """
    return f"guarded/{ads}/{guard}/{detector}"


def campaign_cells(
    cfg: CampaignConfig,
    guards: tuple[str, ...] | None = None,
    points: tuple[str, ...] | None = None,
) -> list[DriveCell]:
    """Every driving cell of a campaign: per ADS its unguarded runs, then its runs guarded by
    each guard (spec names; default: those of ``cfg.guard_refs``) with each detector of
    :attr:`~.config.CampaignConfig.guarded_by`, then the frontier's runs
    (:func:`~.frontier.frontier_runs`) guarded at each operating point (``points``: their
    plan names; default: those of ``cfg.frontier``). The cells are independent: a guarded run
    needs the monitors, not the unguarded run.

    >>> from deepguard.testbed.config import quick_demo_config
    >>> [c.key for c in campaign_cells(quick_demo_config())][1:3]
    ['unguarded/dave2/fog@1/track1000', 'guarded/dave2/deepguard-calibrated/vae/nominal/track1000']
    """
    from .frontier import frontier_points, frontier_runs

    if points is None and cfg.frontier is None:
        points = ()
    if guards is None or points is None:
        from .guards import load_guards

        plans = load_guards(cfg.guard_refs, allow_unproved=cfg.allow_unproved)
        guards = tuple(plans) if guards is None else guards
        points = tuple(frontier_points(cfg, plans)) if points is None else points
    unguarded = [DriveCell(ads, "", s, t) for ads in cfg.ads for s, t in cfg.runs]
    cells: list[DriveCell] = []
    for ads in cfg.ads:
        cells += [c for c in unguarded if c.ads == ads]
        cells += [
            DriveCell(ads, detector, setting, track, guard)
            for guard in guards
            for detector in cfg.guarded_by
            for setting, track in cfg.runs
        ]
        cells += [
            DriveCell(ads, detector, setting, track, point)
            for point in points
            for detector in cfg.guarded_by
            for setting, track in frontier_runs(cfg)
        ]
    return cells


@dataclass
class CellRunner:
    """Drives cells with one process's artifacts: the ADS drivers by name, the guarding
    monitors by detector, the built guards by spec name (:class:`~.guards.GuardPlan`: spec and
    compiled automaton, never recompiled here) and each ADS's calibrated signal monitors (by
    ADS, then guard, then signal name). Each guarded cell gets a guard of its own
    (:func:`~.guard_builder.build_guard`: its monitors and a fresh enforcer); the drivers and
    monitors are reset at the start of every run (:func:`~.loop.drive`), so a cell's result
    depends only on the cell, not on what the process drove before."""

    cfg: CampaignConfig
    store: CellStore
    drivers: dict[str, Any]
    monitors: dict[str, Any]
    guards: dict[str, Any]
    signals: dict[str, dict[str, Any]]

    def run(self, cell: DriveCell) -> dict[str, Any]:
        """Drive ``cell`` into the store (unless done); its summary."""
        from .guard_builder import GuardMonitors, build_guard

        driver = self.drivers[cell.ads]
        if not cell.detector:
            return drive_cell(self.store, cell.run, self.cfg, CellDriver(cell.ads, driver))
        monitor = self.monitors[cell.detector]
        calibrated = self.signals.get(cell.ads, {}).get(cell.guard, {})
        guard = build_guard(self.guards[cell.guard], GuardMonitors(monitor, calibrated))
        # DeepGuard's Table 4 threshold for this detector
        who = CellDriver(cell.ads, driver, guard, cell.detector, monitor.bands.cuts[0])
        return drive_cell(self.store, cell.run, self.cfg, who)


@dataclass(frozen=True)
class CellDriver:
    """Who drives a cell: the ADS (its name and driver) and, for a guarded cell, the guard
    (:func:`~.guard_builder.build_guard`) with the detector and threshold its log names.
    Unguarded cells keep their frames (they are scored offline)."""

    ads: str
    driver: Any
    guard: Any = None
    detector: str = ""
    threshold: float | None = None

    @property
    def save_frames(self) -> bool:
        """Whether the run's frames are recorded (unguarded runs)."""
        return self.guard is None


def drive_cell(
    store: CellStore, run: RecordedRun, cfg: CampaignConfig, who: CellDriver
) -> dict[str, Any]:
    """Drive one run (guarded when ``who`` has a guard) into its cell; its summary."""
    from .anomalies import AnomalyConfig, Ramp
    from .loop import DriveConfig, drive

    if store.done(run.key):
        return store.summary(run.key)
    setting = run.setting
    anomaly = AnomalyConfig(
        kind=setting.kind if setting else "none",
        ramp=Ramp(start=cfg.ramp_start, duration=cfg.ramp_steps, hi=setting.intensity)
        if setting
        else Ramp(),
        seed=run.track,
    )
    config = DriveConfig(
        model=who.ads,
        track=run.track,
        steps=cfg.steps,
        anomaly=anomaly,
        guarded=who.guard is not None,
        spec=cfg.spec,
        save_frames=who.save_frames,
        detector=who.detector,
        threshold=who.threshold,
    )
    store.start(run.key)
    log = store.path(run.key) / "run.csv"
    result = drive(config, who.driver, who.guard, log=log)
    summary = {
        "misbehaviours": [m.step for m in result.misbehaviours],
        "crashes": result.crashes,
        "max_level": result.max_level,
        "handovers": result.handovers,
        "interventions": result.interventions,
        "seconds": result.seconds,
        "steps": result.steps,
    }
    store.mark(run.key, summary)
    return summary


def read_logs(store: CellStore, runs: list[RecordedRun]) -> dict[str, dict[str, np.ndarray]]:
    """The recorded log of every run, by cell key (:class:`~.errors.TestbedError` naming the
    cell when one cannot be read)."""
    logs = {}
    for run in runs:
        with cell_file(run.key):
            logs[run.key] = read_run(store.root / run.key / "run.csv")
    return logs


@contextmanager
def cell_file(key: str) -> Iterator[None]:
    """Reading a cached file of cell ``key``: what fails becomes a
    :class:`~.errors.TestbedError` that names the cell.

    >>> try:
    ...     with cell_file("unguarded/dave2/nominal/track1000"):
    ...         raise EOFError("No data left in file")
    ... except TestbedError as exc:
    ...     print(exc)  # doctest: +ELLIPSIS
    cell unguarded/dave2/nominal/track1000: cannot read its files (No data left in file); ...
    """
    try:
        yield
    except TestbedError as exc:
        raise TestbedError(f"cell {key}: {exc}") from exc
    except (OSError, ValueError, EOFError, KeyError, zipfile.BadZipFile, zlib.error) as exc:
        raise TestbedError(
            f"cell {key}: cannot read its files ({exc}); delete the cell's folder to compute "
            "it again"
        ) from exc


def errors_cell(store: CellStore, key: str, run: RecordedRun, scorer: Any) -> np.ndarray:
    """Raw per-frame errors (``scorer(frames)``) on the frames recorded by ``run``, cached in
    cell ``key``."""
    path = store.root / key / "errors.npy"
    if store.done(key) and path.is_file():
        with cell_file(key):
            return np.load(path)
    with cell_file(run.key), np.load(store.root / run.key / "run.frames.npz") as z:
        frames = z["frames"]
    errors = np.asarray(scorer(frames), dtype=np.float64)
    store.path(key)
    np.save(path, errors)
    store.mark(key, {"frames": int(len(errors))})
    return errors
