"""Who drives a campaign's cells: this process, a local process pool, or a Ray cluster.

The driving cells of a campaign (:func:`~.runs.campaign_cells`) are independent, so they can
run anywhere that sees the output folder and the artifact cache. The campaign's driver process
builds the artifacts first (:mod:`.artifacts`); then an executor drives the cells that are not
done yet:

* :class:`SerialExecutor` — one after the other in this process (``--workers 1``, the default);
* :class:`LocalExecutor` — a pool of ``workers`` processes on this machine
  (``--executor local --workers N``);
* :class:`RayExecutor` — tasks of a Ray cluster (``--executor ray [--address ADDR]``; the
  ``ray`` extra, imported only here and only then).

A worker receives the guards built by the driver (each :class:`~.guards.GuardPlan`: spec and
compiled automaton, pickled; no worker reads or compiles a spec), loads the other artifacts from
the cache (never trains: a missing one is an error), checks their fingerprints against the
driver's, drives with one torch thread, and keeps its artifacts for its next cells. A worker killed
mid-cell leaves the cell without its ``done.json`` (written last, with the sha256 of each file
of the cell): the cell is driven again by another worker, up to ``max_retries`` times. Since
every cell resets the ADS, the monitor and the enforcer, and seeds its track and anomaly by its
own inputs, a cell's result does not depend on the executor, the
worker or the order: the results are those of the serial run.

>>> make_executor("local", workers=1)
SerialExecutor()
>>> make_executor("local", workers=2)
LocalExecutor(workers=2, max_retries=3)
"""

from __future__ import annotations

import os
import warnings
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

from deepguard.specs.tool import install_command

from .cells import CellStore, artifact_fingerprints
from .config import CampaignConfig
from .errors import TestbedError
from .runs import CellRunner, DriveCell

if TYPE_CHECKING:
    from concurrent.futures import Future

    from .guards import GuardPlan

#: The executors of ``deepguard evaluate --executor``.
EXECUTORS = ("local", "ray")

ExecutorName = Literal["local", "ray"]

#: Why ``--executor ray`` is refused without Ray.
RAY_MISSING = f"--executor ray needs Ray, which is not installed: {install_command('ray')}"

#: Called with each cell as it is done.
Advance = Callable[[DriveCell], None]


@dataclass(frozen=True)
class WorkerContext:
    """What a worker needs to drive cells: the campaign, its cells folder, the artifact cache,
    the fingerprints of the artifacts the driver built (a worker refuses other ones) and the
    guards the driver built, by name (:func:`~.guards.load_guards`; handed over as they are)."""

    cfg: CampaignConfig
    cells: Path
    cache: Path
    fingerprints: dict[str, str] = field(default_factory=dict)
    guards: dict[str, GuardPlan] = field(default_factory=dict)


@dataclass(frozen=True)
class CellJob:
    """How an executor drives a campaign's cells: with this process's ``runner`` (driving
    here) or in workers given ``context``, calling ``advance`` with each cell once it is done."""

    runner: CellRunner
    context: WorkerContext
    advance: Advance


class Executor(Protocol):
    """Drives cells (:class:`CellJob`)."""

    def run(self, cells: Sequence[DriveCell], job: CellJob) -> None: ...


def drive_cells(
    executor: Executor,
    cells: Sequence[DriveCell],
    runner: CellRunner,
    context: WorkerContext,
    progress: bool,
) -> None:
    """Drive the cells that are not done yet with ``executor`` (``runner``: this process's,
    for an executor that drives here; ``context``: for workers), a progress bar over all."""
    from tqdm import tqdm

    todo = [c for c in cells if not runner.store.done(c.key)]
    with tqdm(
        total=len(cells), initial=len(cells) - len(todo), desc="cells", disable=not progress
    ) as bar:
        if todo:
            executor.run(todo, CellJob(runner, context, lambda _cell: bar.update()))


@dataclass(frozen=True)
class SerialExecutor:
    """Every cell in this process, one after the other, with the driver's own artifacts."""

    def run(self, cells: Sequence[DriveCell], job: CellJob) -> None:
        """Drive ``cells`` here."""
        import torch

        torch.set_num_threads(1)
        for cell in cells:
            job.runner.run(cell)
            job.advance(cell)


# --------------------------------------------------------------------------- the workers' side
_RUNNER: tuple[WorkerContext, CellRunner] | None = None


def worker_runner(context: WorkerContext) -> CellRunner:
    """This worker process's runner for ``context``: the artifacts loaded from the cache once
    (:class:`TestbedError` if they are not those the driver built), one torch thread."""
    global _RUNNER
    import torch

    torch.set_num_threads(1)
    if _RUNNER is not None and _RUNNER[0] == context:
        return _RUNNER[1]
    from .artifacts import ads_signals, load_ads, load_monitor

    cfg, cache = context.cfg, context.cache
    guards = dict(context.guards)
    if not guards:
        raise TestbedError(
            f"worker {os.getpid()}: the driver handed over no built guards (WorkerContext.guards)"
        )
    drivers = {ads: load_ads(ads, cfg, cache) for ads in cfg.ads}
    monitors = {name: load_monitor(name, cfg, cache) for name in cfg.guarded_by}
    for ads, driver in drivers.items():
        prints = artifact_fingerprints(ads, driver, monitors)
        changed = sorted(k for k, v in prints.items() if context.fingerprints.get(k, v) != v)
        if changed:
            raise TestbedError(
                f"worker {os.getpid()}: the cache {cache} holds other {', '.join(changed)} than "
                "the driver built: the workers must see the driver's --cache"
            )
    from deepguard.monitors.errors import GammaFitWarning

    with warnings.catch_warnings():
        # the driver made the same fits and sums their Gamma warnings up once for the run
        warnings.simplefilter("ignore", GammaFitWarning)
        signals = {
            ads: ads_signals(guards, ads, driver, cfg, cache) for ads, driver in drivers.items()
        }
    runner = CellRunner(cfg, CellStore(context.cells), drivers, monitors, guards, signals)
    _RUNNER = (context, runner)
    return runner


def drive_in_worker(context: WorkerContext, cell: DriveCell) -> str:
    """Drive one cell in a worker process (the task of the pool and Ray executors); its key."""
    worker_runner(context).run(cell)
    return cell.key


def _given_up(cell: DriveCell, tries: int) -> TestbedError:
    return TestbedError(
        f"cell {cell.key}: its worker died {tries} times while driving it; giving up "
        "(the cells done so far are kept: rerun the command to resume)"
    )


# --------------------------------------------------------------------------- local processes
@dataclass(frozen=True)
class LocalExecutor:
    """A pool of ``workers`` processes on this machine (spawned: each starts clean, with one
    torch thread), at most one cell per worker at a time. A worker that dies (killed, out of
    memory) breaks the pool: the cells it and the others were driving are driven again by a
    new pool; a cell whose worker died more than ``max_retries`` times is given up."""

    workers: int = 2
    max_retries: int = 3

    def run(self, cells: Sequence[DriveCell], job: CellJob) -> None:
        """Drive ``cells`` in the pool."""
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        store = job.runner.store
        deaths: dict[str, int] = {}
        todo = list(cells)
        while todo:
            spawn = multiprocessing.get_context("spawn")
            pool = ProcessPoolExecutor(self.workers, mp_context=spawn)
            try:
                lost = self._drain(pool, todo, job)
            finally:
                pool.shutdown(wait=True, cancel_futures=True)
            for cell in lost:
                if store.done(cell.key):  # finished just before the pool broke
                    job.advance(cell)
                    continue
                deaths[cell.key] = deaths.get(cell.key, 0) + 1
                if deaths[cell.key] > self.max_retries:
                    raise _given_up(cell, deaths[cell.key])
            todo = [c for c in todo if not store.done(c.key)]

    def _drain(self, pool: Any, todo: list[DriveCell], job: CellJob) -> list[DriveCell]:
        """Feed ``todo`` to ``pool``, ``workers`` cells in flight; the cells lost with the
        pool if a worker died (empty when all were driven)."""
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        queue = deque(todo)
        in_flight: dict[Future[str], DriveCell] = {}
        while queue or in_flight:
            while queue and len(in_flight) < self.workers:
                cell = queue.popleft()
                in_flight[pool.submit(drive_in_worker, job.context, cell)] = cell
            finished, _ = wait(in_flight, return_when=FIRST_COMPLETED)
            lost = []
            for future in finished:
                cell = in_flight.pop(future)
                error = future.exception()
                if error is None:
                    job.advance(cell)
                elif isinstance(error, BrokenProcessPool):
                    lost.append(cell)
                else:
                    raise error
            if lost:  # the pool is broken: the cells still in flight are lost with it
                return lost + list(in_flight.values())
        return []


# --------------------------------------------------------------------------- Ray
def _ray() -> Any:
    """The ``ray`` module; :class:`TestbedError` naming the extra when it is not installed."""
    try:
        import ray
    except ImportError:
        raise TestbedError(RAY_MISSING) from None
    return ray


@dataclass(frozen=True)
class RayExecutor:
    """Cells as tasks of a Ray cluster (one CPU each). Without ``address`` a local cluster of
    ``workers`` CPUs is started for the campaign (no dashboard) and shut down after it; with
    one, the campaign connects to that cluster, whose nodes must see the output folder and the
    cache at the same paths. At most ``workers`` cells are in flight (default: the cluster's
    CPUs). A task whose worker dies is retried by Ray, up to ``max_retries`` times."""

    address: str | None = None
    workers: int | None = None
    max_retries: int = 3

    def run(self, cells: Sequence[DriveCell], job: CellJob) -> None:
        """Drive ``cells`` on the cluster."""
        ray = _ray()
        started = not ray.is_initialized()
        if started:
            self._init(ray)
        try:
            task = ray.remote(num_cpus=1, max_retries=self.max_retries, retry_exceptions=False)(
                drive_in_worker
            )
            window = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
            shared = ray.put(job.context)
            queue, in_flight = deque(cells), {}
            while queue or in_flight:
                while queue and len(in_flight) < window:
                    cell = queue.popleft()
                    in_flight[task.remote(shared, cell)] = cell
                ready, _ = ray.wait(list(in_flight), num_returns=1)
                for ref in ready:
                    cell = in_flight.pop(ref)
                    try:
                        ray.get(ref)
                    except (ray.exceptions.WorkerCrashedError, ray.exceptions.OutOfMemoryError):
                        raise _given_up(cell, self.max_retries + 1) from None
                    job.advance(cell)
        finally:
            if started:
                ray.shutdown()

    def _init(self, ray: Any) -> None:
        """Connect to ``address``, or start a bounded local cluster without a dashboard."""
        if self.address is not None:
            ray.init(address=self.address, log_to_driver=False)
            return
        ray.init(
            address="local",
            num_cpus=self.workers or os.cpu_count() or 1,
            include_dashboard=False,
            object_store_memory=256 * 2**20,
            log_to_driver=False,
        )


def make_executor(
    name: ExecutorName = "local", workers: int | None = None, address: str | None = None
) -> Executor:
    """The executor of ``deepguard evaluate --executor NAME --workers N [--address ADDR]``:
    ``local`` with one worker (the default) drives in this process. Refuses (with
    :class:`TestbedError`) what cannot work, before anything is trained.

    >>> make_executor("ray", workers=2)
    RayExecutor(address=None, workers=2, max_retries=3)
    >>> try:
    ...     make_executor("local", address="10.0.0.1:6379")
    ... except TestbedError as exc:
    ...     print(exc)
    --address is for --executor ray
    """
    if workers is not None and workers < 1:
        raise TestbedError(f"--workers must be at least 1, got {workers}")
    if name == "local":
        if address is not None:
            raise TestbedError("--address is for --executor ray")
        return SerialExecutor() if (workers or 1) == 1 else LocalExecutor(workers=workers or 1)
    if name == "ray":
        from importlib.util import find_spec

        if find_spec("ray") is None:  # refused now, not after the artifacts are built
            raise TestbedError(RAY_MISSING)
        return RayExecutor(address=address, workers=workers)
    raise TestbedError(f"unknown executor {name!r}; known: {', '.join(EXECUTORS)}")
