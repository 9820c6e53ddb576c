"""Per-signal cost and loop ratio (issue 12): what each new signal costs a frame, and what it
costs the closed loop.

1. **Per-frame cost**, p50/p99 of ``SignalMonitor.step`` per stage, the clock's own overhead
   subtracted (``bench_timing.latency_stats``): the vehicle-state stages stepped
   over the :class:`~deepguard.monitors.VehicleReading` of a recorded expert drive; MC-dropout
   (T = 8, 16) and a 3-member deep ensemble on the testbed's DAVE-2 stepped over the drive's
   frames; the VAE novelty ``Monitor`` (as ``deepguard bench`` builds it) and one DAVE-2
   forward for comparison. The DAVE-2 weights are **untrained** (the cost of a forward does
   not depend on the weights); the ensemble members are three seeds of the untrained network.
2. **Loop ratio** guarded / unguarded steps per second in the testbed's closed loop
   (``testbed.loop.drive``), per signal: a one-signal v2 spec built in memory (``"S >= B1"``
   warns, ``"S >= B3"`` stops and disengages; proved by ``deepguard.proofs.check``), plus the
   combination novelty + cross-track error + time-to-line-crossing. The cut points are far above
   anything a run reaches and the human never takes over, so both runs spend every step on the
   ADS and the ratio measures the guard's cost, not hand-overs (``max_level`` says so). Runs
   alternate A B A B; the ratio is of the best run of each (other load only slows a run
   down), the median of pairs is given too, as in ``deepguard bench``.

Run (one torch thread by default)::

    .venv/bin/python benchmarks/bench_signals.py --json /tmp/signals.json
    .venv/bin/python benchmarks/bench_signals.py --quick          # CI-sized
"""

from __future__ import annotations

import argparse
import copy
import json
import os
import platform
import statistics
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

#: Cut points no run reaches (every score here is far below a million): the loop's guard
#: computes every signal but never restricts the command.
NEVER_CUTS = {"B1": 1_000_000.0, "B2": 2_000_000.0, "B3": 4_000_000.0}
VEHICLE_SIGNALS = (
    "cross_track_error",
    "drift_rate",
    "time_to_line_crossing",
    "heading_error",
    "steering_oscillation",
)
FRAME_SIGNALS = ("mc_dropout_t8", "mc_dropout_t16", "ensemble_k3", "novelty")
COMBINED = ("novelty", "cross_track_error", "time_to_line_crossing")
RECORD_TRACK = 3  # the track deepguard bench trains its VAE on
LOOP_TRACK = 1000


# ---------------------------------------------------------------------------- inputs
def record_drive(steps: int, track: int = RECORD_TRACK) -> tuple[Any, list[Any]]:
    """The expert's drive on ``track``: (frames, one ``VehicleReading`` per frame).

    The reading is the state the frame shows and the steering the expert issues on it.
    """
    import numpy as np

    from deepguard.monitors import reading_from_state
    from deepguard.testbed.expert import Expert
    from deepguard.testbed.sim import FPS, ROAD_HALF_WIDTH, ZOOM_FRAMES, CarRacingSim

    sim, expert = CarRacingSim(seed=track), Expert()
    frame = sim.reset()
    for _ in range(ZOOM_FRAMES):
        frame = sim.step(np.array([0.0, 0.0, 0.0]))
    frames, readings = [], []
    try:
        for _ in range(steps):
            command = expert.act(sim)
            frames.append(frame)
            readings.append(reading_from_state(sim.state(), command[0], 1 / FPS, ROAD_HALF_WIDTH))
            frame = sim.step(command)
            if sim.state().wheels_on_road == 0:
                frame = sim.restart()
    finally:
        sim.close()
    return np.asarray(frames, dtype=np.uint8), readings


def never_bands() -> Any:
    """Resolved bands at :data:`NEVER_CUTS` (a signal monitor needs bands to give zones)."""
    from deepguard.specs import ResolvedBands

    return ResolvedBands(cuts=tuple(NEVER_CUTS.values()), zones=("N", *NEVER_CUTS))


def vehicle_stages() -> dict[str, Callable[[], Any]]:
    """Name → factory of every vehicle-state stage (and the std variant of oscillation)."""
    from deepguard.monitors import vehicle

    return {
        "cross_track_error": vehicle.CrossTrackError,
        "drift_rate": vehicle.DriftRate,
        "time_to_line_crossing": vehicle.TimeToLineCrossing,
        "heading_error": vehicle.HeadingError,
        "steering_oscillation": vehicle.SteeringOscillation,
        "steering_oscillation_std": lambda: vehicle.SteeringOscillation(measure="std"),
    }


def dave2(seed: int) -> Any:
    """An untrained DAVE-2 initialised from ``seed`` (torch's global RNG left as it was)."""
    import torch

    from deepguard.testbed.models import build_model

    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        return build_model("dave2").eval()


def frame_monitors(ads: Any, novelty: Any) -> dict[str, Any]:
    """Name → frame monitor: MC-dropout T = 8 and 16 on a copy of the ADS (the loop scores on
    a thread of its own while the ADS runs, and MC-dropout switches dropout modules to train
    mode, so it must not share the ADS's module), a 3-seed ensemble, and ``novelty``."""
    from deepguard.monitors import DeepEnsemble, MCDropout, SignalMonitor
    from deepguard.testbed.models import preprocess

    bands = never_bands()
    return {
        "mc_dropout_t8": SignalMonitor(
            MCDropout(copy.deepcopy(ads), preprocess, passes=8), bands, name="mc_dropout_t8"
        ),
        "mc_dropout_t16": SignalMonitor(
            MCDropout(copy.deepcopy(ads), preprocess, passes=16), bands, name="mc_dropout_t16"
        ),
        "ensemble_k3": SignalMonitor(
            DeepEnsemble([dave2(seed) for seed in (0, 1, 2)], preprocess), bands, name="ensemble_k3"
        ),
        "novelty": novelty,
    }


def novelty_monitor(frames: Any, epochs: int) -> Any:
    """The VAE novelty ``Monitor`` as ``deepguard bench`` builds it (``epochs`` on ``frames``,
    AR filter, the calibrated paper spec's bands)."""
    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    det = make_detector("vae", epochs=epochs, progress=False)
    det.fit(frames)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    return Monitor.from_detector(det, spec, filter="ar")


# ---------------------------------------------------------------------------- cost
def time_steps(step: Callable[[Any], Any], inputs: Sequence[Any], overhead_ns: float) -> dict:
    """p50/p99/mean µs of ``step`` over ``inputs`` (``bench_timing.latency_stats``)."""
    from bench_timing import latency_stats, time_calls

    return latency_stats(time_calls(lambda i, x: step(x), list(inputs)), overhead_ns)


def cost_row(monitor: Any, inputs: Sequence[Any], repeats: int, overhead_ns: float) -> dict:
    """``monitor.step`` timed over ``inputs`` ``repeats`` times (reset before each pass, after
    a warm-up); ``faults`` counts faulted verdicts of one pass (0: the normal path timed)."""
    from bench_timing import latency_stats, time_calls

    for x in inputs[: min(20, len(inputs))]:  # warm-up
        monitor.step(x)
    samples: list[float] = []
    for _ in range(repeats):
        monitor.reset()
        samples += time_calls(lambda i, x: monitor.step(x), list(inputs))
    monitor.reset()
    faults = sum(bool(getattr(monitor.step(x), "fault", False)) for x in inputs)
    monitor.reset()
    row = latency_stats(samples, overhead_ns)
    row["faults"] = faults
    return row


def bench_cost(
    frames: Any, readings: list[Any], monitors: Mapping[str, Any], ads: Any, reading_repeats: int
) -> dict[str, Any]:
    """The per-frame cost rows: vehicle stages, frame monitors, one DAVE-2 forward."""
    from bench_timing import clock_overhead_ns

    from deepguard.monitors import SignalMonitor
    from deepguard.testbed.models import ADSDriver

    overhead = clock_overhead_ns()
    rows: dict[str, Any] = {"clock_overhead_ns": overhead}
    for name, make in vehicle_stages().items():
        monitor = SignalMonitor(make(), never_bands(), name=name)
        rows[name] = cost_row(monitor, readings, reading_repeats, overhead)
        rows[name]["input"] = f"{len(readings)} readings of an expert drive × {reading_repeats}"
    for name, monitor in monitors.items():
        rows[name] = cost_row(monitor, frames, 1, overhead)
        rows[name]["input"] = f"{len(frames)} frames of an expert drive"
    driver = ADSDriver(ads, "dave2")
    for frame in frames[:20]:
        driver.steer(frame)
    rows["dave2_forward"] = time_steps(driver.steer, frames, overhead)
    rows["dave2_forward"]["input"] = f"{len(frames)} frames (ADSDriver.steer, one forward)"
    rows |= guard_rows(readings, overhead)
    return rows


def guard_rows(readings: list[Any], overhead_ns: float) -> dict[str, Any]:
    """What a guarded loop step costs beside its signals, with one vehicle signal (cross-track
    error): ``guard_decide`` is ``Guard.decide`` (the signal's step on the reading, the v2
    enforcer step);
    ``guard_loop_step`` adds the hand-off to the scoring thread that ``drive`` pays every step
    (``Guard.score_async`` + ``result()``, here with no frame monitor)."""
    from deepguard.enforcer import Enforcer, Guard, OnReading, compile_spec
    from deepguard.monitors import CrossTrackError, SignalMonitor

    name = "cross_track_error"
    signal = SignalMonitor(CrossTrackError(), never_bands(), name=name)
    guard = Guard({name: OnReading(signal)}, Enforcer(compile_spec(guard_spec([name]))))
    command = (0.1, 0.5, 0.0)

    def decide(reading: Any) -> Any:
        return guard.decide({}, command, 12.0, reading=reading)

    def loop_step(reading: Any) -> Any:
        verdicts = guard.score_async(None).result()
        return guard.decide(verdicts, command, 12.0, reading=reading)

    rows = {}
    try:
        for key, step in (("guard_decide", decide), ("guard_loop_step", loop_step)):
            for reading in readings[:50]:  # warm-up (and the worker thread's start)
                step(reading)
            rows[key] = time_steps(step, readings * 5, overhead_ns)
            rows[key]["input"] = f"{len(readings)} readings × 5, one vehicle signal"
    finally:
        guard.close()
    return rows


# ---------------------------------------------------------------------------- loop
def guard_spec(signals: Sequence[str]) -> Any:
    """A v2 spec over ``signals`` (all at :data:`NEVER_CUTS`): any ``>= B1`` warns, any
    ``>= B3`` brakes and disengages. Built in memory, read by ``load_spec``."""
    import yaml

    from deepguard.specs import load_spec

    def trigger(band: str) -> Any:
        atoms = [f"{s} >= {band}" for s in signals]
        return atoms[0] if len(atoms) == 1 else {"any": atoms}

    document = {
        "spec_version": 2,
        "name": "bench-" + "-".join(signals).replace("_", "-")[:60],
        "requirements": {
            "SR1": {"kind": "lane_keeping", "max_cross_track_error": 3.0},
            "SR2": {"kind": "no_collision"},
        },
        "signals": {s: {"scale": "error", "cuts": dict(NEVER_CUTS)} for s in signals},
        "levels": [
            {"name": "warn", "trigger": trigger("B1"), "protects": ["SR1"],
             "actions": ["lane_departure_warning"]},
            {"name": "stop", "trigger": trigger("B3"), "protects": ["SR1", "SR2"],
             "actions": ["lane_departure_warning", "emergency_brake", "safe_disengagement"]},
        ],
    }  # fmt: skip
    return load_spec(yaml.safe_dump(document, sort_keys=False))


def loop_guards(monitors: Mapping[str, Any]) -> dict[str, tuple[dict, dict]]:
    """Loop row → (frame monitors, vehicle-signal monitors): one row per signal and the
    combination :data:`COMBINED`."""
    from deepguard.monitors import SignalMonitor

    def vehicle(*names: str) -> dict[str, Any]:
        stages = vehicle_stages()
        return {n: SignalMonitor(stages[n](), never_bands(), name=n) for n in names}

    rows: dict[str, tuple[dict, dict]] = {n: ({}, vehicle(n)) for n in VEHICLE_SIGNALS}
    rows |= {n: ({n: monitors[n]}, {}) for n in FRAME_SIGNALS}
    rows["combined"] = ({"novelty": monitors["novelty"]}, vehicle(*COMBINED[1:]))
    return rows


def bench_loop_row(
    driver: Any, frame: Mapping[str, Any], vehicle: Mapping[str, Any], steps: int, repeats: int
) -> dict[str, Any]:
    """Guarded / unguarded steps per second with one guard, runs alternating A B A B."""
    from deepguard.enforcer import Enforcer, Guard, OnReading, compile_spec
    from deepguard.proofs import check
    from deepguard.testbed.loop import DriveConfig, drive

    spec = guard_spec([*frame, *vehicle])
    automaton = compile_spec(spec)
    monitors = {**frame, **{name: OnReading(m) for name, m in vehicle.items()}}
    guard_of_run = Guard(monitors, Enforcer(automaton))
    plain = DriveConfig(track=LOOP_TRACK, steps=steps)
    guarded = plain.model_copy(update={"guarded": True, "human_delay": steps + 1})
    raw, guard, levels, handovers = [], [], [], []
    for _ in range(repeats):  # alternate, so both see the same machine load
        raw.append(drive(plain, driver).steps_per_second)
        res = drive(guarded, driver, guard_of_run)
        guard.append(res.steps_per_second)
        levels.append(res.max_level)
        handovers.append(res.handovers)
    pairs = [g / r for g, r in zip(guard, raw)]
    return {
        "signals": [*frame, *vehicle],
        "proved": check(automaton).holds,
        "unguarded_steps_per_s": round(max(raw), 1),
        "guarded_steps_per_s": round(max(guard), 1),
        "ratio": round(max(guard) / max(raw), 3),  # best of each: load only slows a run down
        "ratio_median_of_pairs": round(statistics.median(pairs), 3),
        # what the guard adds to a control step, best runs (compare with the per-frame cost)
        "added_ms_per_step": round(1000 / max(guard) - 1000 / max(raw), 3),
        "unguarded_runs": [round(x, 1) for x in raw],
        "guarded_runs": [round(x, 1) for x in guard],
        "max_level": max(levels),
        "handovers": sum(handovers),
    }


def loop_support() -> str:
    """Why the loop rows cannot run here ('' when ``drive`` takes a guard of any monitors)."""
    import inspect

    from deepguard.testbed.loop import drive

    if "guard" not in inspect.signature(drive).parameters:
        return "testbed.loop.drive takes no Guard"
    return ""


def bench_loop(
    driver: Any, monitors: Mapping[str, Any], steps: int, repeats: int, echo: Callable
) -> dict[str, Any]:
    """Every loop row (``{"skipped": why}`` when ``drive`` cannot take a guard)."""
    why = loop_support()
    if why:
        return {"skipped": why}
    rows: dict[str, Any] = {}
    for name, (frame, vehicle) in loop_guards(monitors).items():
        echo(f"bench_signals: loop {name} ...")
        rows[name] = bench_loop_row(driver, frame, vehicle, steps, repeats)
    return rows


# ---------------------------------------------------------------------------- report
def _time(us: float) -> str:
    return f"{us:.2f} µs" if us < 1000 else f"{us / 1000:.2f} ms"


def table(results: Mapping[str, Any]) -> str:
    """The cost and loop rows as two Markdown tables."""
    lines = ["| signal | p50 | p99 | samples | faults |", "|---|---|---|---|---|"]
    for name, row in results["cost"].items():
        if isinstance(row, dict):
            lines.append(
                f"| `{name}` | {_time(row['median_us'])} | {_time(row['p99_us'])} "
                f"| {row['samples']} | {row.get('faults', '')} |"
            )
    loop = results["loop"]
    head = ("guard", "unguarded steps/s", "guarded steps/s", "ratio (best)",
            "ratio (median of pairs)", "added per step", "max level")  # fmt: skip
    lines += ["", "| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    if "skipped" in loop:
        lines.append(f"| (skipped: {loop['skipped']}) | | | | | | |")
        return "\n".join(lines)
    for name, row in loop.items():
        lines.append(
            f"| `{name}` | {row['unguarded_steps_per_s']} | {row['guarded_steps_per_s']} "
            f"| {row['ratio']:.3f} | {row['ratio_median_of_pairs']:.3f} "
            f"| {row['added_ms_per_step']:.2f} ms | {row['max_level']} |"
        )
    return "\n".join(lines)


def machine(args: argparse.Namespace) -> dict[str, Any]:
    """The machine and the run's parameters."""
    import torch

    return {
        "platform": platform.platform(),
        "machine": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_average": [round(x, 2) for x in os.getloadavg()],
        "python": platform.python_version(),
        "torch": torch.__version__,
        "threads": args.threads,
        "quick": args.quick,
        "steps": args.steps,
        "repeats": args.repeats,
        "frames": args.frames,
        "reading_repeats": args.reading_repeats,
        "ads": "dave2, untrained weights (cost only)",
    }


def parse(argv: Sequence[str] | None) -> argparse.Namespace:
    """The command line; ``--quick`` fills in CI-sized defaults."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="few steps and repeats (CI-sized)")
    p.add_argument("--json", default=None, help="write the results here")
    p.add_argument("--steps", type=int, default=None, help="control steps per loop run (300)")
    p.add_argument("--repeats", type=int, default=None, help="A/B run pairs per guard (5)")
    p.add_argument("--frames", type=int, default=None, help="frames of the drive timed (300)")
    p.add_argument("--reading-repeats", type=int, default=None, help="passes over readings (20)")
    p.add_argument("--threads", type=int, default=1, help="torch threads (1)")
    p.add_argument("--no-loop", action="store_true", help="per-frame cost only")
    args = p.parse_args(argv)
    quick = {"steps": 40, "repeats": 1, "frames": 60, "reading_repeats": 5}
    full = {"steps": 300, "repeats": 5, "frames": 400, "reading_repeats": 20}
    for key, value in (quick if args.quick else full).items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    return args


def run(args: argparse.Namespace, echo: Callable[[str], object] = print) -> dict[str, Any]:
    """Record a drive, build the monitors, measure the cost rows and the loop rows."""
    import torch

    from deepguard.monitors import Monitor
    from deepguard.testbed.models import ADSConfig, ADSDriver

    t0 = time.perf_counter()
    torch.set_num_threads(args.threads)
    results: dict[str, Any] = {"meta": machine(args)}
    echo("bench_signals: recording an expert drive, training the VAE ...")
    frames, readings = record_drive(max(args.frames, 200 if args.quick else 400))
    epochs = 1 if args.quick else 2
    ads = dave2(0)
    monitors = frame_monitors(ads, novelty_monitor(frames, epochs))
    echo("bench_signals: per-frame cost ...")
    results["cost"] = bench_cost(
        frames[: args.frames], readings, monitors, ads, args.reading_repeats
    )
    results["meta"]["load_average_after_cost"] = [round(x, 2) for x in os.getloadavg()]
    if args.no_loop:
        results["loop"] = {"skipped": "--no-loop"}
    else:
        driver = ADSDriver(ads, "dave2", ADSConfig(threads=args.threads))
        loop_monitors = dict(monitors)
        # the same detector and filter, at cut points no run reaches
        loop_monitors["novelty"] = Monitor.from_detector(
            monitors["novelty"].detector, never_bands(), filter="ar"
        )
        results["loop"] = bench_loop(driver, loop_monitors, args.steps, args.repeats, echo)
    results["meta"]["novelty"] = f"vae, {epochs} epoch(s) on {len(frames)} expert frames"
    results["meta"]["load_average_end"] = [round(x, 2) for x in os.getloadavg()]
    results["meta"]["wall_s"] = round(time.perf_counter() - t0, 1)
    return results


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark, print the tables, write ``--json``."""
    args = parse(argv)
    results = run(args)
    print(table(results))
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
