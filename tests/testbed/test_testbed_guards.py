"""Campaign guards named by spec (shipped names, YAML paths), the testbed's signal names, the
vehicle readings a guard sees along a recorded run, the open-loop replay of a guard, and the
closed loop with a multi-signal guard; plus the design property of the shipped combined guard:
novelty alone never stops the car."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from deepguard.enforcer import Enforcer
from deepguard.specs import Verdict
from deepguard.testbed.config import load_campaign
from deepguard.testbed.errors import TestbedError
from deepguard.testbed.guard_builder import GuardMonitors, build_guard
from deepguard.testbed.guards import (
    TESTBED_SIGNALS,
    calibrate_signal_monitor,
    load_guard,
    load_guards,
    readings_of,
    vehicle_stage,
)
from deepguard.testbed.runs import campaign_cells
from deepguard.testbed.survival import replay_levels

AWARE = "deepguard-aware"


def test_the_shipped_combined_guard_reads_novelty_from_frames_and_drift_from_the_vehicle():
    plan = load_guard(AWARE)
    assert plan.spec.spec_version == 2
    assert plan.frame_signals == ("novelty",)
    assert plan.vehicle_signals == ("cte",)
    assert plan.stop_level == 4


def test_novelty_alone_never_demands_a_stop_in_the_combined_guard():
    """Exhaustively over the automaton: from every state below the stop level, no symbol whose
    drift signals are nominal and unfaulted leads to the stop level, whatever novelty says."""
    plan = load_guard(AWARE)
    a = plan.automaton
    table = a.table
    cte = a.signals.index("cte")
    checked = 0
    for s, state in enumerate(a.states):
        if state.level >= plan.stop_level or state.mode != "auto":
            continue
        for i, sym in enumerate(a.alphabet):
            calm_drift = sym.bands[cte] == 0
            if not calm_drift or any(sym.faults) or sym.human != "none":
                continue
            checked += 1
            assert a.states[table.next_state[s][i]].level < plan.stop_level, (
                state.name,
                a.describe_symbol(i),
            )
    assert checked > 0


def test_a_guard_spec_given_by_path_loads_and_a_relative_path_is_read_beside_the_campaign(
    tmp_path: Path,
):
    spec = Path("examples/specs/v2-two-signals.yaml").read_text()
    (tmp_path / "mine.yaml").write_text(spec.replace("two-signal-four-level", "my-guard"))
    (tmp_path / "c.yaml").write_text(
        "name: c\ndetectors: [vae]\nguards: [deepguard-calibrated, mine.yaml]\n"
    )
    cfg = load_campaign(tmp_path / "c.yaml")
    assert list(load_guards(cfg.guard_refs)) == ["deepguard-calibrated", "my-guard"]
    keys = {c.key.split("/")[2] for c in campaign_cells(cfg) if c.detector}
    assert keys == {"deepguard-calibrated", "my-guard"}


def test_a_guard_reading_a_signal_the_testbed_lacks_is_refused_naming_the_known_ones(
    tmp_path: Path,
):
    spec = Path("examples/specs/v2-two-signals.yaml").read_text()
    (tmp_path / "g.yaml").write_text(spec.replace("uncertainty", "lidar"))
    with pytest.raises(TestbedError, match="lidar") as info:
        load_guard(str(tmp_path / "g.yaml"))
    assert all(name in str(info.value) for name in TESTBED_SIGNALS)


def test_a_missing_guard_file_is_refused_naming_it():
    with pytest.raises(TestbedError, match="no-such.yaml"):
        load_guard("no-such.yaml")


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=1, max_size=30))
def test_the_reading_at_a_step_is_the_state_the_frame_was_taken_in(ctes: list[float]):
    n = len(ctes)
    log = {
        "cte": np.array(ctes),
        "heading_error": np.zeros(n),
        "speed": np.linspace(1, 2, n),
        "steering": np.linspace(-1, 1, n),
    }
    readings = readings_of(log)
    assert [r.cte for r in readings] == [ctes[0], *ctes[:-1]]  # the state after step i-1
    assert [r.steering for r in readings] == pytest.approx(log["steering"].tolist())


def _calibrated(name: str) -> object:
    plan = load_guard(AWARE)
    rng = np.random.default_rng(0)
    runs = []
    for _ in range(3):
        log = {
            "cte": rng.normal(0, 0.3, 400),
            "heading_error": rng.normal(0, 0.02, 400),
            "speed": np.full(400, 15.0),
            "steering": rng.normal(0, 0.1, 400),
        }
        runs.append(readings_of(log))
    return calibrate_signal_monitor(name, vehicle_stage(name), runs, plan.spec.signals[name])


def test_the_replayed_combined_guard_stops_on_drift_not_on_novelty():
    plan = load_guard(AWARE)
    cte = _calibrated("cte")
    n = 60
    log = {
        "steering": np.zeros(n),
        "throttle": np.full(n, 0.5),
        "brake": np.zeros(n),
        "speed": np.full(n, 15.0),
    }
    novelty_bands = plan.spec.signals["novelty"].resolve(lambda far: {0.05: 1.0, 0.01: 2.0}[far])
    bands = {"novelty": novelty_bands, "cte": cte.bands}
    enforcer = Enforcer(plan.automaton, bands=bands)
    unfamiliar = {"novelty": np.full(n, 5.0), "cte": np.zeros(n)}
    levels = replay_levels(plan, enforcer, unfamiliar, log)
    assert levels.max() == 2  # warns and eases off, never stops
    b1, b2, b3 = cte.bands.cuts
    slight = {**unfamiliar, "cte": np.full(n, (b1 + b2) / 2)}
    assert replay_levels(plan, enforcer, slight, log).max() == 3  # drift under novelty: slow
    drifting = {**unfamiliar, "cte": np.full(n, (b2 + b3) / 2)}
    assert replay_levels(plan, enforcer, drifting, log).max() == plan.stop_level
    familiar = {"novelty": np.zeros(n), "cte": np.full(n, (b2 + b3) / 2)}
    assert replay_levels(plan, enforcer, familiar, log).max() == 1  # the same drift: a warning
    far_off = {"novelty": np.zeros(n), "cte": np.full(n, b3 * 1.1)}
    assert replay_levels(plan, enforcer, far_off, log).max() == plan.stop_level


def test_the_loop_drives_a_multi_signal_guard_with_vehicle_signals(tmp_path: Path):
    from deepguard.testbed.loop import DriveConfig, drive
    from deepguard.testbed.models import ADSDriver, build_model
    from deepguard.testbed.recording import read_run

    class Calm:
        def reset(self) -> None:
            pass

        def step(self, frame: object) -> Verdict:
            return Verdict(zone=0, score=0.0, error=0.0)

    plan = load_guard(AWARE)
    cte = _calibrated("cte")
    seen: list[object] = []

    class Recording:
        def __init__(self, inner: object) -> None:
            self.inner = inner
            self.bands = inner.bands

        def reset(self) -> None:
            self.inner.reset()

        def step(self, reading: object) -> Verdict:
            seen.append(reading)
            return self.inner.step(reading)

    cfg = DriveConfig(track=1001, steps=40, guarded=True)
    driver = ADSDriver(build_model("dave2"), "dave2")
    log = tmp_path / "run.csv"
    monitors = GuardMonitors(Calm(), {"cte": Recording(cte)}, rebanded=False)
    result = drive(cfg, driver, build_guard(plan, monitors), log=log)
    run = read_run(log)
    assert result.steps == 40 and len(seen) == 40
    assert all(str(b).startswith("novelty=") and "cte=" in str(b) for b in run["band"])
    assert np.isfinite(run["heading_error"]).all()
    # every signal's score and band has a column of its own; the shared ones are kept
    for name in ("novelty", "cte"):
        label = [f"{name}={b}" for b in run[f"band_{name}"]]
        assert all(part in str(b).split() for part, b in zip(label, run["band"]))
    assert (run["score_novelty"] == 0.0).all() and (run["score"] == 0.0).all()
    cte.reset()  # the scores logged are those of the cte monitor on the readings it saw
    expected = [cte.step(reading).score for reading in list(seen)]
    assert run["score_cte"] == pytest.approx(expected, rel=1e-5, abs=1e-9)


def test_guards_declaring_one_signal_with_other_cut_points_each_get_their_own(tmp_path: Path):
    from deepguard.testbed.guards import calibrated_signals

    spec = Path("specs/deepguard-aware.yaml").read_text()
    other = spec.replace("name: deepguard-aware", "name: tighter").replace(
        "cuts: {B1: 0.01, B2: 0.003, B3: 0.001}", "cuts: {B1: 0.05, B2: 0.01, B3: 0.003}"
    )
    assert other != spec.replace("name: deepguard-aware", "name: tighter")
    (tmp_path / "tighter.yaml").write_text(other)
    plans = load_guards([AWARE, str(tmp_path / "tighter.yaml")])
    rng = np.random.default_rng(1)
    logs = [
        {
            "cte": rng.normal(0, 0.3, 300),
            "heading_error": np.zeros(300),
            "speed": np.full(300, 15.0),
            "steering": rng.normal(0, 0.1, 300),
        }
        for _ in range(2)
    ]
    plans = {**plans, "again": replace(load_guard(AWARE), name="again")}  # same cuts, new name
    out = calibrated_signals(plans, logs, [], driver=None)
    assert set(out) == {AWARE, "tighter", "again"}
    assert out["tighter"]["cte"].bands.cuts[0] < out[AWARE]["cte"].bands.cuts[0]
    assert out["again"]["cte"] is out[AWARE]["cte"]  # same cut points: one calibration


def test_after_a_restart_the_guard_reads_the_restarted_car_not_the_crash():
    log = {
        "cte": np.array([0.5, 3.2, 0.1, 0.2]),
        "heading_error": np.array([0.0, 0.4, 0.0, 0.0]),
        "speed": np.array([15.0, 19.0, 0.3, 1.0]),
        "steering": np.zeros(4),
        "restart": np.array([0, 1, 0, 0]),
    }
    r = readings_of(log)
    assert (r[1].cte, r[1].speed) == (0.5, 15.0)  # the state before the crash step
    assert (r[2].cte, r[2].heading_error, r[2].speed) == (0.0, 0.0, 0.0)  # at rest, centreline
    assert r[3].cte == 0.1


def test_a_stop_latched_at_one_misbehaviour_does_not_predict_the_next_after_the_restart():
    plan = load_guard("deepguard")
    enforcer = Enforcer(plan.automaton, bands=plan.spec.signals["novelty"].resolve())
    n = 6
    log = {
        "steering": np.zeros(n),
        "throttle": np.full(n, 0.5),
        "brake": np.zeros(n),
        "speed": np.full(n, 10.0),
        "restart": np.array([0, 1, 0, 0, 0, 0]),
    }
    novelty = np.array([0.5, 0.5, 0.0, 0.0, 0.0, 0.0])  # B3, then calm after the restart
    levels = replay_levels(plan, enforcer, {"novelty": novelty}, log)
    assert levels[:2].tolist() == [3.0, 3.0] and levels[2:].max() == 0.0
