"""``deepguard bench``: the guard's speed and memory, side by side, in one run (on demand).

Rows (each skipped, with the reason, when its extra is not installed):

- ``enforcer`` vs ``rtamt``: µs per step, median and p99 of per-step timings (the clock's own
  overhead subtracted), on one random score trace; rtamt runs the persistence check the
  enforcer's self-healing window decides, ``historically[0:k](score > θ)`` with k =
  ``timing.warning_after`` and θ = B1 (the enforcer does more: band abstraction, automaton
  step, command edit, audit). Also the enforcer with a durable ``JsonlSink``;
- ``monitors``: ``Monitor.step`` p50/p99 per detector (each trained one epoch on synthetic
  road-like frames) and batched ``score_batch`` frames/s;
- ``loop``: guarded / unguarded CarRacing steps per second with a small (untrained) DAVE-2
  ADS and a VAE monitor trained on frames the expert collects, guarded by the testbed's one
  guard builder; the human never takes over in the guarded run, so both runs spend every step
  on the ADS. Runs alternate; the ratio is of the best run of each (other load only slows a run
  down), the median of pairs is shown too;
- ``rss``: peak RSS (``ru_maxrss``) of a fresh process that imports only
  ``deepguard.enforcer`` + ``deepguard.specs`` and steps 100,000 times
  (``rss_enforcer_only.py``), and of one that loads a saved monitor and steps its guard
  (``rss_monitor_guard.py``).

Targets (issue 10): enforcer ≤ 2 µs/step median and ≥ 3× faster than rtamt, loop ratio ≥ 0.8,
enforcer-only peak RSS ≤ 60 MB. A program of this folder, not of a package (it uses every
package): ``deepguard bench`` runs it, or run it directly.

Run: ``python benchmarks/bench_guard.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench_report import render_bench
from bench_timing import clock_overhead_ns, latency_stats, score_trace, time_calls

#: This folder: the RSS programs run beside this file.
HERE = Path(__file__).resolve().parent

TARGETS = {
    "enforcer_median_us": 2.0,
    "speedup_vs_rtamt": 3.0,
    "loop_ratio": 0.8,
    "enforcer_only_rss_mb": 60.0,
}
COMMAND = (0.05, 0.5, 0.0)

# ru_maxrss survives fork + exec: a child forked from this (large) process would report this
# process's peak. A small launcher forks the measured process, so its ru_maxrss is its own.
_LAUNCHER = (
    "import subprocess, sys; sys.exit(subprocess.run([sys.executable, *sys.argv[1:]]).returncode)"
)


def bench_enforcer(steps: int, rtamt_steps: int) -> dict[str, Any]:
    """Enforcer (in-memory audit and durable JSONL sink) vs rtamt on one score trace."""
    from deepguard.enforcer import AuditLog, Enforcer, compile_spec
    from deepguard.specs import load_spec, shipped_spec_path

    spec = load_spec(shipped_spec_path("deepguard"))
    automaton, bands = compile_spec(spec), spec.signals["novelty"].resolve()
    scores = score_trace(steps)
    overhead = clock_overhead_ns()
    enforcer = Enforcer(automaton, bands=bands)
    step = enforcer.step
    time_calls(lambda i, s: step(s, COMMAND, 8.0), scores[:5000])  # warm up
    enforcer.reset()
    ours = latency_stats(time_calls(lambda i, s: step(s, COMMAND, 8.0), scores), overhead)
    ours["audited"] = enforcer.audit.last_seq
    out: dict[str, Any] = {"clock_overhead_ns": overhead, "steps": steps, "enforcer": ours}
    with tempfile.TemporaryDirectory() as tmp, AuditLog.open(Path(tmp) / "a.jsonl") as log:
        durable = Enforcer(automaton, bands=bands, audit=log)
        jsonl_scores = scores[: min(steps, 50_000)]
        out["enforcer_jsonl"] = latency_stats(
            time_calls(lambda i, s: durable.step(s, COMMAND, 8.0), jsonl_scores), overhead
        )
        out["enforcer_jsonl"]["audited"] = log.last_seq
    try:
        import rtamt
    except ImportError:
        out["rtamt"] = {"skipped": "rtamt is not installed (pip install 'deepguard-rt[bench]')"}
        return out
    k, theta = spec.timing.warning_after, spec.signals["novelty"].cuts["B1"]
    monitor = rtamt.StlDiscreteTimeSpecification()
    monitor.declare_var("score", "float")
    monitor.declare_var("out", "float")
    monitor.spec = f"out = historically[0:{k}](score > {theta})"
    monitor.parse()
    theirs = latency_stats(
        time_calls(lambda i, s: monitor.update(i, [("score", s)]), scores[:rtamt_steps]),
        overhead,
    )
    theirs["formula"] = monitor.spec
    from importlib.metadata import version

    theirs["version"] = version("rtamt")
    out["rtamt"] = theirs
    out["speedup_vs_rtamt"] = round(theirs["median_us"] / max(ours["median_us"], 1e-3), 1)
    return out


def synthetic_frames(n: int, seed: int = 0) -> Any:
    """Road-like 96×96×3 uint8 frames: grass, a grey road band that drifts, noise."""
    import numpy as np

    rng = np.random.default_rng(seed)
    out = np.empty((n, 96, 96, 3), dtype=np.uint8)
    out[...] = (60, 160, 60)
    cols = np.arange(96)
    for i in range(n):
        out[i, :, np.abs(cols - (48 + 15 * np.sin(i / 40))) < 14] = (105, 105, 105)
    noise = rng.integers(-8, 9, size=out.shape)
    return np.clip(out.astype(np.int16) + noise, 0, 255).astype(np.uint8)


def bench_monitors(detectors: tuple[str, ...], steps: int, batch: int) -> dict[str, Any]:
    """``Monitor.step`` p50/p99 (ms) and batched frames/s per detector."""
    import numpy as np

    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path

    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    frames = synthetic_frames(max(400, steps, batch))
    rows: dict[str, Any] = {}
    for name in detectors:
        t0 = time.perf_counter()
        det = make_detector(name, epochs=1, progress=False)
        det.fit(frames[:400])
        mon = Monitor.from_detector(det, spec, filter="ar")
        fit_s = time.perf_counter() - t0
        for frame in frames[:20]:
            mon.step(frame)
        mon.reset()
        lat = np.empty(steps)
        faults = 0
        for i in range(steps):
            t0 = time.perf_counter()
            faults += mon.step(frames[i]).fault
            lat[i] = time.perf_counter() - t0
        mon.score_batch(frames[:64])
        t0 = time.perf_counter()
        mon.score_batch(frames[:batch])
        fps = batch / (time.perf_counter() - t0)
        p50, p99 = np.percentile(lat * 1e3, [50, 99])
        rows[name] = {
            "p50_ms": round(float(p50), 3),
            "p99_ms": round(float(p99), 3),
            "batch_frames_per_s": round(fps),
            "fit_s": round(fit_s, 1),
            "faults": int(faults),
        }
    return rows


def bench_loop(steps: int, repeats: int, workdir: Path, threads: int) -> dict[str, Any]:
    """Guarded vs unguarded CarRacing loop speed; saves the VAE monitor for the RSS row."""
    import numpy as np

    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path
    from deepguard.testbed.data import CollectConfig, collect
    from deepguard.testbed.guard_builder import guard_of_spec
    from deepguard.testbed.loop import DriveConfig, drive
    from deepguard.testbed.models import ADSDriver, build_model

    t0 = time.perf_counter()
    data = collect(CollectConfig(seeds=(3,), steps=400, every=1), save=False, progress=False)
    frames = data["frames"]
    det = make_detector("vae", epochs=2, progress=False)
    det.fit(frames)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    monitor = Monitor.from_detector(det, spec, filter="ar")
    monitor.save(workdir / "monitor")
    np.save(workdir / "frames.npy", frames[:200])
    setup_s = time.perf_counter() - t0
    import torch

    torch.set_num_threads(threads)
    driver = ADSDriver(build_model("dave2"), "dave2")
    guard_of_run = guard_of_spec("deepguard-calibrated", monitor)
    plain = DriveConfig(track=1000, steps=steps)
    guarded = DriveConfig(track=1000, steps=steps, guarded=True, human_delay=steps + 1)
    raw, guard = [], []
    for _ in range(repeats):  # alternate, so both see the same machine load
        raw.append(drive(plain, driver).steps_per_second)
        guard.append(drive(guarded, driver, guard_of_run).steps_per_second)
    pairs = [g / r for g, r in zip(guard, raw)]
    return {
        "steps": steps,
        "repeats": repeats,
        "threads": threads,
        "unguarded_steps_per_s": round(max(raw), 1),
        "guarded_steps_per_s": round(max(guard), 1),
        # best of each: other load only ever slows a run down
        "ratio": round(max(guard) / max(raw), 3),
        "ratio_median_of_pairs": round(statistics.median(pairs), 3),
        "unguarded_runs": [round(x, 1) for x in raw],
        "guarded_runs": [round(x, 1) for x in guard],
        "setup_s": round(setup_s, 1),
        "ads": "dave2 (untrained weights: speed only)",
        "monitor": "vae, 2 epochs on 400 expert frames (track 3)",
    }


def _child(program: str, *args: object) -> dict[str, Any]:
    """Run the benchmark program ``program`` of this folder in a fresh process; its figures."""
    done = subprocess.run(
        [sys.executable, "-c", _LAUNCHER, str(HERE / program), *map(str, args)],
        capture_output=True,
        text=True,
        timeout=240,
        check=False,
    )
    if done.returncode != 0:
        return {"error": done.stderr.strip().splitlines()[-1:] or [f"exit {done.returncode}"]}
    result = json.loads(done.stdout.strip().splitlines()[-1])
    result["peak_rss_mb"] = round(result.pop("ru_maxrss_kb") / 1024, 1)
    return result


def bench_rss(workdir: Path | None, threads: int, steps: int = 100_000) -> dict[str, Any]:
    """Peak RSS of an enforcer-only process and (with a saved monitor) of monitor + enforcer."""
    out: dict[str, Any] = {"enforcer_only": _child("rss_enforcer_only.py", steps)}
    out["enforcer_only"]["steps"] = steps
    if workdir is not None and (workdir / "monitor").exists():
        monitor, frames = workdir / "monitor", workdir / "frames.npy"
        out["monitor_enforcer"] = _child("rss_monitor_guard.py", monitor, frames, 500, threads)
        out["monitor_enforcer"]["steps"] = 500
    else:
        out["monitor_enforcer"] = {"skipped": "no monitor (the loop row was skipped)"}
    return out


def _row(make: Callable[[], dict[str, Any]], needs: str) -> dict[str, Any]:
    """Run one row; a missing extra skips it, any other failure is reported, not raised."""
    try:
        return make()
    except ModuleNotFoundError as exc:
        return {"skipped": f"{needs} is not installed ({exc.name} missing)"}
    except Exception as exc:  # noqa: BLE001 - one broken row must not hide the others
        return {"error": f"{type(exc).__name__}: {exc}"}


def _checks(results: dict[str, Any]) -> dict[str, Any]:
    enf = results["enforcer"]
    figures = {
        "enforcer_median_us": enf.get("enforcer", {}).get("median_us"),
        "speedup_vs_rtamt": enf.get("speedup_vs_rtamt"),
        "loop_ratio": results["loop"].get("ratio"),
        "enforcer_only_rss_mb": results["rss"]["enforcer_only"].get("peak_rss_mb"),
    }
    checks = {}
    for key, value in figures.items():
        target = TARGETS[key]
        at_most = key.endswith(("_us", "_mb"))  # times and memory: lower is better
        met = None if value is None else (value <= target if at_most else value >= target)
        checks[key] = {"value": value, "target": target, "met": met}
    return checks


def run_bench(
    quick: bool = False,
    detectors: tuple[str, ...] | None = None,
    threads: int = 2,
    loop_threads: int = 1,
    echo: Callable[[str], object] = print,
) -> dict[str, Any]:
    """Every row, in one process (the RSS rows in fresh child processes); returns the results.

    ``threads``: torch threads of the monitor rows; ``loop_threads``: of the loop row (one, as
    on a vehicle computer that runs the ADS and the guard side by side).
    """
    t0 = time.perf_counter()
    results: dict[str, Any] = {
        "meta": {
            "machine": platform.processor() or platform.machine(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "quick": quick,
            "threads": threads,
            "loop_threads": loop_threads,
        }
    }
    steps = 50_000 if quick else 200_000
    echo("bench: enforcer vs rtamt ...")
    results["enforcer"] = _row(lambda: bench_enforcer(steps, min(steps, 50_000)), "rtamt")

    def monitors() -> dict[str, Any]:
        import torch

        from deepguard.monitors import DETECTORS

        torch.set_num_threads(threads)
        names = detectors if detectors is not None else tuple(DETECTORS)
        return bench_monitors(names, steps=100 if quick else 300, batch=256 if quick else 1024)

    echo("bench: monitors (one epoch per detector on synthetic frames) ...")
    results["monitors"] = _row(monitors, "the monitors extra (torch)")
    with tempfile.TemporaryDirectory(prefix="deepguard-bench-") as tmp:
        echo("bench: guarded vs unguarded CarRacing loop ...")
        results["loop"] = _row(
            lambda: bench_loop(150 if quick else 300, 2 if quick else 5, Path(tmp), loop_threads),
            "the testbed extra (gymnasium[box2d])",
        )
        echo("bench: peak RSS ...")
        results["rss"] = _row(lambda: bench_rss(Path(tmp), threads), "deepguard")
    results["checks"] = _checks(results)
    results["meta"]["wall_s"] = round(time.perf_counter() - t0, 1)
    return results


def writable(path: str) -> str | None:
    """Why ``path`` cannot be written (checked before minutes of benchmarking), or ``None``.

    >>> writable("/nonexistent-folder/results.json")
    'No such file or directory'
    """
    existed = os.path.lexists(path)
    try:
        with open(path, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        return exc.strerror or str(exc)
    if not existed:
        os.unlink(path)
    return None


def main(argv: list[str] | None = None) -> int:
    """Run the rows side by side and print them (and write ``--json FILE``)."""
    p = argparse.ArgumentParser(prog="deepguard bench", description=__doc__.splitlines()[0])
    p.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    p.add_argument("--quick", action="store_true", help="fewer steps (a rough figure, ~1 min)")
    p.add_argument("--threads", type=int, default=2, help="torch threads, monitor rows (2)")
    p.add_argument("--loop-threads", type=int, default=1, help="torch threads, loop row (1)")
    p.add_argument("--detectors", nargs="*", metavar="NAME", help="monitor rows (default: all)")
    args = p.parse_args(argv)
    if args.json and (why := writable(args.json)):
        print(f"error: cannot write --json {args.json}: {why}", file=sys.stderr)
        return 2
    results = run_bench(
        quick=args.quick,
        detectors=tuple(args.detectors) if args.detectors else None,
        threads=args.threads,
        loop_threads=args.loop_threads,
        echo=lambda text: print(text, file=sys.stderr, flush=True),
    )
    print(render_bench(results))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as handle:
            json.dump(results, handle, indent=2)
        print(f"results written to {args.json}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
