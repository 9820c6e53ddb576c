"""The loop rows of ``deepguard bench``: guarded / unguarded CarRacing steps per second, one row
per guard and camera-monitor backend, and one for the MC-dropout signal.

Each row is ``repeats`` interleaved pairs (an unguarded run, then the guarded run, so both see
the same machine load); the row's ratio is the median of the pairs' ratios. The ADS is a small
DAVE-2 with untrained weights (speed only); the human never takes over, so every step of both
runs spends its time on the ADS. Rows:

- ``paper/<backend>``: the calibrated paper guard (``deepguard-calibrated``) fed by the saved
  VAE camera monitor scored by ``<backend>`` (:data:`deepguard.monitors.BACKENDS`);
- ``aware/<backend>``: the shipped ``deepguard-aware`` guard (novelty and the cross-track
  error), the same camera monitor, the cross-track error's FAR cut points placed by a stand-in
  calibration (θ = -0.4·ln FAR m: 1.8 / 2.3 / 2.8 m; the cost does not depend on them);
- ``mc_dropout_t8``: a guard on the ADS's MC-dropout spread alone (T = 8 passes, on a copy of
  the ADS: the loop scores on a thread of its own while the ADS runs), cut points that never
  fire.

Imported by :mod:`bench_guard` (this folder is on ``sys.path`` when it runs).
"""

from __future__ import annotations

import copy
import math
import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: the loop rows' track and the guard every camera row builds
LOOP_TRACK = 1000


def interleaved_pairs(driver: Any, guard: Any, steps: int, repeats: int) -> dict[str, Any]:
    """``repeats`` pairs of an unguarded and a guarded run; the median ratio of the pairs."""
    from deepguard.testbed.loop import DriveConfig, drive

    plain = DriveConfig(track=LOOP_TRACK, steps=steps)
    guarded = DriveConfig(track=LOOP_TRACK, steps=steps, guarded=True, human_delay=steps + 1)
    raw, grd, levels = [], [], []
    for _ in range(repeats):
        raw.append(drive(plain, driver).steps_per_second)
        run = drive(guarded, driver, guard)
        grd.append(run.steps_per_second)
        levels.append(run.max_level)
    pairs = [g / r for g, r in zip(grd, raw)]
    unguarded, guarded_sps = statistics.median(raw), statistics.median(grd)
    return {
        "ratio": round(statistics.median(pairs), 3),
        "pairs": [round(p, 3) for p in pairs],
        "unguarded_steps_per_s": round(unguarded, 1),
        "guarded_steps_per_s": round(guarded_sps, 1),
        # what the guard adds to a control step (medians)
        "added_ms_per_step": round(1000 / guarded_sps - 1000 / unguarded, 3),
        "max_level": max(levels),
    }


def aware_guard(camera: Any) -> Any:
    """``deepguard-aware`` fed by ``camera`` and a cross-track-error monitor (module doc)."""
    from deepguard.monitors import SignalMonitor
    from deepguard.monitors.vehicle import CrossTrackError
    from deepguard.testbed.guard_builder import GuardMonitors, build_guard
    from deepguard.testbed.guards import load_guard

    plan = load_guard("deepguard-aware")
    bands = plan.spec.signals["cte"].resolve(lambda far: -0.4 * math.log(far))
    cte = SignalMonitor(CrossTrackError(), bands, name="cte")
    return build_guard(plan, GuardMonitors(camera=camera, calibrated={"cte": cte}))


def mc_dropout_guard(driver: Any, passes: int = 8) -> Any:
    """A guard on the MC-dropout spread of a copy of the ADS alone (module doc)."""
    from bench_signals import guard_spec, never_bands

    from deepguard.enforcer import Enforcer, Guard, compile_spec
    from deepguard.monitors import MCDropout, SignalMonitor
    from deepguard.testbed.models import preprocess

    name = f"mc_dropout_t{passes}"
    stage = MCDropout(copy.deepcopy(driver.model), preprocess, passes=passes)
    monitor = SignalMonitor(stage, never_bands(), name=name)
    return Guard({name: monitor}, Enforcer(compile_spec(guard_spec([name])))), stage


def loop_rows(
    monitor_dir: Path,
    steps: int,
    repeats: int,
    backends: tuple[str, ...],
    echo: Callable[[str], object],
) -> dict[str, Any]:
    """Every loop row (module doc) on the saved camera monitor in ``monitor_dir``."""
    from deepguard.monitors import Monitor
    from deepguard.testbed.guard_builder import guard_of_spec
    from deepguard.testbed.models import ADSDriver, build_model

    driver = ADSDriver(build_model("dave2"), "dave2")
    rows: dict[str, Any] = {
        "steps": steps,
        "repeats": repeats,
        "ads": "dave2 (untrained weights: speed only)",
    }
    for backend in backends:
        camera = Monitor.load(monitor_dir, backend=backend)
        echo(f"bench: loop, paper guard, {backend} monitor ...")
        rows[f"paper/{backend}"] = interleaved_pairs(
            driver, guard_of_spec("deepguard-calibrated", camera), steps, repeats
        )
        echo(f"bench: loop, deepguard-aware, {backend} monitor ...")
        rows[f"aware/{backend}"] = interleaved_pairs(driver, aware_guard(camera), steps, repeats)
    echo("bench: loop, MC-dropout T=8 ...")
    guard, stage = mc_dropout_guard(driver)
    rows["mc_dropout_t8"] = interleaved_pairs(driver, guard, steps, repeats)
    rows["mc_dropout_t8"]["shared_layers"] = stage.shared_layers
    return rows
