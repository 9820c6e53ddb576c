"""Resumed campaigns check their cache (issue 20, item 5): every cell's marker lists the sha256
and size of each of its files, written last; on resume a cell whose file was truncated, cut,
removed or replaced, or whose marker is from an older version, is computed again with one line
on stderr naming it, and a cell file that cannot be read names its cell. The cells here are the
smallest there are: one 60-step nominal run of an untrained DAVE-2 and its errors cell."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from deepguard.testbed.cells import CellStore
from deepguard.testbed.config import AnomalySetting, CampaignConfig
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.executors import CellJob, SerialExecutor, drive_cells
from deepguard.testbed.runs import CellRunner, DriveCell, campaign_cells, errors_cell, read_logs

#: One cell of 60 steps: its run.csv has 61 lines (the header, then a row a step).
CFG = CampaignConfig(
    name="resume",
    detectors=("vae",),
    anomalies=(AnomalySetting(kind="fog"),),
    train_tracks=(1,),
    test_tracks=(1000,),
    steps=60,
    ramp_start=10,
    ramp_steps=20,
)
CELL = campaign_cells(CFG, guards=())[0]
ERRORS = f"errors/dave2/mean/{CELL.key}"


def mean_error(frames: np.ndarray) -> np.ndarray:
    """A stand-in detector: each frame's mean pixel."""
    return frames.reshape(len(frames), -1).mean(axis=1)


class Recording(SerialExecutor):
    """A serial executor that records the cells it is given."""

    given: list[DriveCell] = []

    def run(self, cells, job: CellJob) -> None:
        type(self).given += list(cells)
        super().run(cells, job)


@pytest.fixture(scope="module")
def driver():
    import torch

    from deepguard.testbed.models import ADSDriver, build_model

    torch.manual_seed(0)
    return ADSDriver(build_model("dave2"), "dave2")


def resume(root: Path, driver) -> tuple[list[DriveCell], np.ndarray]:
    """Resume the one-cell campaign in ``root``: the cells driven, and the errors cell."""
    store = CellStore(root)
    Recording.given = []
    runner = CellRunner(CFG, store, {"dave2": driver}, {}, {}, {})
    drive_cells(Recording(), [CELL], runner, None, progress=False)  # type: ignore[arg-type]
    return list(Recording.given), errors_cell(store, ERRORS, CELL.run, mean_error)


@pytest.fixture(scope="module")
def pristine(tmp_path_factory: pytest.TempPathFactory, driver) -> Path:
    """The cells folder of the campaign, driven once."""
    root = tmp_path_factory.mktemp("pristine") / "cells"
    resume(root, driver)
    return root


def log(root: Path) -> bytes:
    return (root / CELL.key / "run.csv").read_bytes()


def frames(root: Path) -> np.ndarray:
    with np.load(root / CELL.key / "run.frames.npz") as z:
        return z["frames"]


def _truncate(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _cut_lines(path: Path) -> None:
    lines = path.read_text().splitlines(keepends=True)
    assert len(lines) == 61
    path.write_text("".join(lines[:30]))


def _legacy(path: Path) -> None:  # a marker as older versions wrote it: the summary alone
    path.write_text(json.dumps(json.loads(path.read_text())["summary"]))


DAMAGES = {
    "run.csv truncated": (CELL.key, "run.csv", _truncate),
    "run.csv cut to 30 lines": (CELL.key, "run.csv", _cut_lines),
    "run.frames.npz truncated": (CELL.key, "run.frames.npz", _truncate),
    "run.frames.npz removed": (CELL.key, "run.frames.npz", Path.unlink),
    "errors.npy truncated": (ERRORS, "errors.npy", _truncate),
    "errors.npy replaced": (ERRORS, "errors.npy", lambda p: np.save(p, np.zeros(60))),
    "marker of an older version": (CELL.key, "done.json", _legacy),
    "marker truncated": (ERRORS, "done.json", _truncate),
}


def test_an_intact_cache_is_used_as_it_is(pristine: Path, driver, tmp_path, capsys) -> None:
    root = tmp_path / "cells"
    shutil.copytree(pristine, root)
    driven, errors = resume(root, driver)
    assert driven == [] and capsys.readouterr().err == ""
    assert log(root) == log(pristine)
    np.testing.assert_array_equal(errors, np.load(pristine / ERRORS / "errors.npy"))


@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_cell_is_computed_again_with_a_line_naming_it(
    pristine: Path, driver, tmp_path: Path, capsys: pytest.CaptureFixture[str], damage: str
) -> None:
    key, name, hurt = DAMAGES[damage]
    root = tmp_path / "cells"
    shutil.copytree(pristine, root)
    capsys.readouterr()
    hurt(root / key / name)
    driven, errors = resume(root, driver)
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"cell {key}: ") and "again" in lines[0]
    assert driven == ([CELL] if key == CELL.key else [])
    # computed again, it is what it was
    assert log(root) == log(pristine)
    np.testing.assert_array_equal(frames(root), frames(pristine))
    np.testing.assert_array_equal(errors, np.load(pristine / ERRORS / "errors.npy"))
    driven, _ = resume(root, driver)  # and checked again, it is intact
    assert driven == [] and capsys.readouterr().err == ""


def test_an_unreadable_cell_file_names_its_cell(pristine: Path, tmp_path: Path) -> None:
    """A file that fails to read although its digest holds (written so, then marked) is a
    TestbedError naming the cell, not a bare parser error."""
    root = tmp_path / "cells"
    shutil.copytree(pristine, root)
    store = CellStore(root)
    (root / CELL.key / "run.csv").write_text("")
    (root / CELL.key / "run.frames.npz").write_bytes(b"PK\x03\x04 not a zip")
    store.mark(CELL.key, store.summary(CELL.key))
    with pytest.raises(TestbedError, match=f"cell {CELL.key}: "):
        read_logs(store, [CELL.run])
    with pytest.raises(TestbedError, match=f"cell {CELL.key}: "):
        errors_cell(store, "errors/dave2/other/x", CELL.run, mean_error)
