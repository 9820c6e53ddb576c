"""One guard builder (testbed/guard_builder.py): every testbed guard is built there, from a
compiled plan and its calibrated monitors; a plan survives pickling (what a worker gets)."""

from __future__ import annotations

import ast
import pickle
from pathlib import Path
from typing import Any

import pytest

from deepguard.enforcer import OnReading
from deepguard.specs import Verdict
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.guard_builder import (
    GuardMonitors,
    banded_camera,
    build_guard,
    camera_only,
    guard_of_spec,
)
from deepguard.testbed.guards import load_guard

ROOT = Path(__file__).resolve().parents[2]
BUILDER = ROOT / "testbed" / "guard_builder.py"


class Camera:
    """A stand-in camera monitor with its own bands."""

    def __init__(self, bands: Any = None, calibration: Any = None) -> None:
        self.bands, self.calibration, self.resets = bands, calibration, 0

    def reset(self) -> None:
        self.resets += 1

    def step(self, frame: object) -> Verdict:
        return Verdict(zone=0, score=0.0, error=0.0)


def _calls(path: Path, names: set[str]) -> list[str]:
    """The calls of ``names`` (as ``Name(`` or ``module.Name(``) in the code of ``path``."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Call):
            func = node.func
            name = func.id if isinstance(func, ast.Name) else getattr(func, "attr", "")
            if name in names:
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} {name}(")
    return found


def test_no_testbed_module_but_the_builder_builds_an_enforcer_or_a_guard() -> None:
    others = [p for p in (ROOT / "testbed").rglob("*.py") if p != BUILDER]
    calls = [c for p in others for c in _calls(p, {"Enforcer", "Guard"})]
    assert calls == []
    assert _calls(BUILDER, {"Enforcer"}) and _calls(BUILDER, {"Guard"})


def test_drive_serve_campaigns_sweeps_and_the_benchmarks_use_the_builder() -> None:
    users = {
        "testbed/cli_drive.py": "guard_of_spec",
        "testbed/udacity/cli.py": "build_guard",
        "testbed/runs.py": "build_guard",
        "testbed/evaluation.py": "build_guard",
        "testbed/sweep.py": "guard_of_spec",
        "benchmarks/bench_guard_loop.py": "guard_of_spec",
        "benchmarks/rss_monitor_guard.py": "guard_of_spec",
    }
    for path, builder in users.items():
        assert _calls(ROOT / path, {builder}), path


def test_the_paper_plan_gets_the_camera_monitor_and_its_bands() -> None:
    plan = load_guard("deepguard")
    bands = plan.spec.signals["novelty"].resolve()
    camera = Camera(bands)
    guard = build_guard(plan, GuardMonitors(camera))
    assert guard.monitors == {"novelty": camera}  # its bands are the plan's: the monitor as it is
    assert guard.enforcer.bands == {"novelty": bands} and guard.reading_signals == ()
    guard.reset()
    assert camera.resets == 1


def test_a_multi_signal_plan_reads_novelty_from_frames_and_cte_from_the_vehicle() -> None:
    plan = load_guard("deepguard-aware")
    cte = Camera()
    guard = build_guard(plan, GuardMonitors(Camera(), {"cte": cte}, rebanded=False))
    assert set(guard.monitors) == {"novelty", "cte"} and guard.reading_signals == ("cte",)
    assert isinstance(guard.monitors["cte"], OnReading) and guard.monitors["cte"].monitor is cte


def test_a_signal_without_its_calibrated_monitor_is_refused() -> None:
    with pytest.raises(TestbedError, match="reads cte"):
        build_guard(load_guard("deepguard-aware"), GuardMonitors(Camera(), rebanded=False))
    with pytest.raises(TestbedError, match="camera monitor"):
        build_guard(load_guard("deepguard"), GuardMonitors())


def test_one_saved_camera_monitor_feeds_only_a_novelty_guard() -> None:
    with pytest.raises(TestbedError, match="also reads cte"):
        camera_only(load_guard("deepguard-aware"), "drive")
    with pytest.raises(TestbedError, match="also reads cte"):
        guard_of_spec("deepguard-aware", Camera())


def test_the_camera_monitor_is_kept_when_its_bands_are_the_plans() -> None:
    plan = load_guard("deepguard")
    camera = Camera(plan.spec.signals["novelty"].resolve())
    assert banded_camera(camera, plan.spec.signals["novelty"]) is camera


def test_the_audit_log_is_opened_once_the_monitors_are_ready() -> None:
    opened: list[int] = []

    def open_audit() -> None:
        opened.append(1)

    aware, paper = load_guard("deepguard-aware"), load_guard("deepguard")
    with pytest.raises(TestbedError):  # no cte monitor
        build_guard(aware, GuardMonitors(Camera(), open_audit=open_audit, rebanded=False))
    assert opened == []
    camera = Camera(paper.spec.signals["novelty"].resolve())
    build_guard(paper, GuardMonitors(camera, open_audit=open_audit))
    assert opened == [1]


@pytest.mark.parametrize("ref", ["deepguard", "deepguard-aware"])
def test_a_built_plan_survives_pickling_unchanged(ref: str) -> None:
    plan = load_guard(ref)
    again = pickle.loads(pickle.dumps(plan))
    assert again == plan and again.fingerprint == plan.fingerprint
    assert again.automaton.table.next_state == plan.automaton.table.next_state
