"""Campaign executors: every cell listed once, parallel campaigns (a local process pool, a local
Ray cluster) giving the serial campaign's results even when a worker is SIGKILLed mid-cell,
resuming without redriving, no state leaking between the cells of one worker, and Ray loaded
only for ``--executor ray``."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deepguard.testbed.cells import CellStore
from deepguard.testbed.config import AnomalySetting, CampaignConfig
from deepguard.testbed.errors import ArtifactMissing, TestbedError
from deepguard.testbed.executors import (
    CellJob,
    LocalExecutor,
    RayExecutor,
    SerialExecutor,
    WorkerContext,
    make_executor,
    worker_runner,
)
from deepguard.testbed.guards import load_guards
from deepguard.testbed.runs import DriveCell, campaign_cells

#: A CI-sized campaign: the quick demo's matrix on smaller budgets (about 10 s of training).
TINY = CampaignConfig(
    name="tiny",
    detectors=("vae",),
    anomalies=(AnomalySetting(kind="fog"),),
    train_tracks=(1, 2, 3),
    test_tracks=(1000,),
    steps=150,
    ramp_start=20,
    ramp_steps=80,
    collect_steps=150,
    ads_epochs=1,
    detector_epochs=1,
)


def tables(out: Path) -> dict:
    """results.json of a campaign, meta.seconds aside."""
    results = json.loads((out / "results.json").read_text())
    del results["meta"]["seconds"]
    return results


@pytest.fixture(scope="module")
def serial(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """(cache, out) of the tiny campaign run serially in this process (artifacts built)."""
    from deepguard.testbed.evaluation import run_campaign

    root = tmp_path_factory.mktemp("serial")
    run_campaign(TINY, root / "out", cache=root / "cache", progress=False)
    return root / "cache", root / "out"


class Killer(threading.Thread):
    """SIGKILLs the first worker process seen driving a cell of ``store`` (by the pid in its
    ``started.json``), while the cell is not done."""

    def __init__(self, store: CellStore, timeout: float = 300.0) -> None:
        super().__init__(daemon=True)
        self.store, self.timeout = store, timeout
        self.killed: tuple[str, int] | None = None

    def run(self) -> None:
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            for key, pid in self.store.running().items():
                if pid != os.getpid() and not self.store.done(key):
                    os.kill(pid, signal.SIGKILL)
                    self.killed = (key, pid)
                    return
            time.sleep(0.01)


def run_with_a_killed_worker(executor, serial: tuple[Path, Path], out: Path) -> None:
    """Run the tiny campaign with ``executor`` while a worker is killed mid-cell; check that
    the cell was driven again by another process and that the results are the serial ones."""
    from deepguard.testbed.evaluation import run_campaign

    cache, serial_out = serial
    killer = Killer(CellStore(out / "cells"))
    killer.start()
    run_campaign(TINY, out, cache=cache, progress=False, executor=executor)
    killer.join(timeout=1)
    assert killer.killed is not None, "no worker was seen driving a cell"
    key, pid = killer.killed
    store = CellStore(out / "cells")
    assert store.done(key) and store.running() == {}
    redriven_by = json.loads((out / "cells" / key / "started.json").read_text())["pid"]
    assert redriven_by != pid  # the killed cell was driven again, by another process
    assert tables(out) == tables(serial_out)


def test_local_pool_survives_a_killed_worker(serial, tmp_path: Path) -> None:
    run_with_a_killed_worker(LocalExecutor(workers=2), serial, tmp_path / "out")


@pytest.mark.slow  # ~16 s of Ray start-up; the local pool's killed-worker test runs by default
def test_ray_survives_a_killed_worker(serial, tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    try:
        run_with_a_killed_worker(RayExecutor(workers=2), serial, tmp_path / "out")
        assert not ray.is_initialized()  # the campaign's local cluster is shut down after it
    finally:
        if ray.is_initialized():
            ray.shutdown()


class Recording(SerialExecutor):
    """A serial executor that records the cells it is given."""

    given: list[DriveCell] = []

    def run(self, cells, job: CellJob) -> None:
        type(self).given += list(cells)
        super().run(cells, job)


def test_a_resumed_campaign_drives_only_the_cells_not_done(serial, tmp_path: Path) -> None:
    from deepguard.testbed.evaluation import run_campaign

    cache, serial_out = serial
    out = tmp_path / "out"
    shutil.copytree(serial_out, out)
    Recording.given = []
    run_campaign(TINY, out, cache=cache, progress=False, executor=Recording())
    assert Recording.given == []  # all done: nothing is driven again
    interrupted = campaign_cells(TINY)[1]
    (out / "cells" / interrupted.key / "done.json").unlink()  # as if killed mid-cell
    run_campaign(TINY, out, cache=cache, progress=False, executor=Recording())
    assert Recording.given == [interrupted]
    assert tables(out) == tables(serial_out)


def test_cells_do_not_depend_on_what_the_worker_drove_before(serial, tmp_path: Path) -> None:
    """One worker's runner (artifacts loaded from the cache) drives the cells in reverse
    order: every run log is the serial run's, byte for byte."""
    cache, out = serial
    context = WorkerContext(TINY, tmp_path / "cells", cache, {}, load_guards(TINY.guard_refs))
    runner = worker_runner(context)
    cells = campaign_cells(TINY)
    for cell in reversed(cells):
        runner.run(cell)
    for cell in cells:
        again = (tmp_path / "cells" / cell.key / "run.csv").read_bytes()
        assert again == (out / "cells" / cell.key / "run.csv").read_bytes(), cell.key


def test_a_worker_drives_with_the_built_guards_it_is_handed_and_compiles_none(
    serial, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The guards travel to a worker pickled (spec + compiled automaton), as a process pool
    sends them; the worker neither reads nor compiles a spec, and drives the serial cell."""
    import pickle

    import deepguard.enforcer
    import deepguard.specs
    import deepguard.testbed.guards

    cache, out = serial
    guards = load_guards(TINY.guard_refs)
    context = pickle.loads(pickle.dumps(WorkerContext(TINY, tmp_path / "cells", cache, {}, guards)))
    assert context.guards == guards

    def refused(*args: object, **kwargs: object) -> None:
        raise AssertionError("a worker read or compiled a guard spec")

    for module, name in (
        (deepguard.enforcer, "compile_spec"),
        (deepguard.specs, "load_spec"),
        (deepguard.testbed.guards, "load_guard"),
        (deepguard.testbed.guards, "load_guards"),
    ):
        monkeypatch.setattr(module, name, refused)
    cell = next(c for c in campaign_cells(TINY, tuple(guards)) if c.detector)
    worker_runner(context).run(cell)
    again = (tmp_path / "cells" / cell.key / "run.csv").read_bytes()
    assert again == (out / "cells" / cell.key / "run.csv").read_bytes()


def test_a_worker_without_the_built_guards_is_refused(tmp_path: Path) -> None:
    with pytest.raises(TestbedError, match="no built guards"):
        worker_runner(WorkerContext(TINY, tmp_path / "cells", tmp_path / "cache", {}))


def test_a_worker_refuses_other_artifacts_than_the_drivers(serial, tmp_path: Path) -> None:
    cache, _ = serial
    guards = load_guards(TINY.guard_refs)
    context = WorkerContext(TINY, tmp_path / "cells", cache, {"ads dave2": "0" * 16}, guards)
    with pytest.raises(TestbedError, match="other ads dave2"):
        worker_runner(context)


def test_a_worker_never_trains(tmp_path: Path) -> None:
    """Artifacts are built by the driver only: a worker whose cache lacks them stops."""
    with pytest.raises(ArtifactMissing):
        empty = tmp_path / "empty-cache"
        worker_runner(
            WorkerContext(TINY, tmp_path / "cells", empty, {}, load_guards(TINY.guard_refs))
        )
    assert not (tmp_path / "empty-cache" / "monitors").exists()


configs = st.builds(
    lambda ads, detectors, guarded, n_anomalies, tracks: CampaignConfig(
        ads=ads,
        detectors=detectors,
        guarded_detectors=tuple(d for d in detectors if d in guarded),
        anomalies=tuple(
            AnomalySetting(kind="fog", intensity=0.5 + i / 10) for i in range(n_anomalies)
        ),
        test_tracks=tracks,
    ),
    ads=st.lists(st.sampled_from(["dave2", "epoch", "chauffeur"]), min_size=1, unique=True).map(
        tuple
    ),
    detectors=st.lists(st.sampled_from(["vae", "dae", "denoising"]), min_size=1, unique=True).map(
        tuple
    ),
    guarded=st.sets(st.sampled_from(["vae", "dae", "denoising"])),
    n_anomalies=st.integers(0, 3),
    tracks=st.lists(st.integers(1000, 1100), min_size=1, max_size=3, unique=True).map(tuple),
)


@settings(max_examples=50, deadline=None)
@given(cfg=configs)
def test_every_run_of_the_campaign_is_one_cell(cfg: CampaignConfig) -> None:
    cells = campaign_cells(cfg)
    assert len({c.key for c in cells}) == len(cells)
    assert len(cells) == len(cfg.ads) * len(cfg.runs) * (1 + len(cfg.guarded_by))
    for ads in cfg.ads:  # every guarded run has its unguarded twin (Table 5 pairs them)
        unguarded = {(c.setting, c.track) for c in cells if c.ads == ads and not c.detector}
        assert unguarded == set(cfg.runs)
        for name in cfg.guarded_by:
            assert {(c.setting, c.track) for c in cells if c.detector == name} == unguarded


def test_executor_options_are_checked_before_anything_runs(monkeypatch) -> None:
    assert make_executor("local") == SerialExecutor()
    assert make_executor("local", workers=3) == LocalExecutor(workers=3)
    with pytest.raises(TestbedError, match="at least 1"):
        make_executor("local", workers=0)
    with pytest.raises(TestbedError, match="--address is for --executor ray"):
        make_executor("local", workers=2, address="127.0.0.1:6379")
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a)
    )
    # the install command that works from a checkout (the distribution is not on the index)
    with pytest.raises(TestbedError, match=r"pip install -e .*\[ray\]"):
        make_executor("ray", workers=2)


def test_ray_is_imported_only_for_the_ray_executor() -> None:
    code = (
        "import sys\n"
        "from deepguard.testbed import cli, evaluation, executors\n"
        "executors.make_executor('local', workers=2)\n"
        "try:\n"
        "    executors.make_executor('ray', workers=2)\n"
        "except executors.TestbedError:\n"
        "    pass  # ray not installed: refused, not imported\n"
        "print('ray' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"]
