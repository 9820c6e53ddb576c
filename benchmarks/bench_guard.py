"""``deepguard bench``: the guard's speed and memory, side by side, in one run (on demand).

Rows (each skipped, with the reason, when its extra is not installed):

- ``enforcer`` vs ``rtamt``: µs per step, median and p99 of per-step timings (the clock's own
  overhead subtracted), on one random score trace; rtamt runs the persistence check the
  enforcer's self-healing window decides, ``historically[0:k](score > θ)`` with k =
  ``timing.warning_after`` and θ = B1 (the enforcer does more: band abstraction, automaton
  step, command edit, audit). Also the enforcer with a durable ``JsonlSink``, and the C backend
  (``Enforcer(..., backend="c")``) through the same Python call, on that trace (where most
  steps intervene and are audited, in Python) and on a nominal trace (no step audited);
- ``monitors``: ``Monitor.step`` p50/p99 per detector and scoring backend (each detector
  trained one epoch on synthetic road-like frames), batched ``score_batch`` frames/s, and the
  share of frames whose band equals the float32 torch monitor's;
- ``loop``: guarded / unguarded CarRacing steps per second with a small (untrained) DAVE-2
  ADS, per guard and camera-monitor backend and for the MC-dropout signal, as the median of
  interleaved pairs (:mod:`bench_guard_loop`), the VAE monitor trained on frames the expert
  collects;
- ``rss``: peak RSS (``ru_maxrss``) of a fresh process that imports only
  ``deepguard.enforcer`` + ``deepguard.specs`` and steps 100,000 times
  (``rss_enforcer_only.py``), and of one that loads a saved monitor and steps its guard
  (``rss_monitor_guard.py``).

Targets (issues 10 and 21): enforcer ≤ 2 µs/step median and ≥ 3× faster than rtamt; the C
backend ≤ 0.5 µs/step including the Python call; the fastest camera-monitor backend
``Monitor.step`` p50 ≤ 0.3 ms and p99 ≤ 0.6 ms; loop ratio ≥ 0.9 with the paper guard and with
``deepguard-aware`` (fastest backend), ≥ 0.75 with MC-dropout T = 8; enforcer-only peak RSS
≤ 60 MB. A program of this folder, not of a package (it uses every
package): ``deepguard bench`` runs it, or run it directly.

Run: ``python benchmarks/bench_guard.py [--quick] [--json FILE]``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from bench_guard_loop import loop_rows
from bench_guard_monitors import bench_monitors, monitor_backends
from bench_report import render_bench
from bench_timing import clock_overhead_ns, latency_stats, score_trace, time_calls

#: This folder: the RSS programs run beside this file.
HERE = Path(__file__).resolve().parent

TARGETS = {
    "enforcer_median_us": 2.0,
    "speedup_vs_rtamt": 3.0,
    "c_backend_median_us": 0.5,
    "monitor_p50_ms": 0.3,
    "monitor_p99_ms": 0.6,
    "loop_ratio_paper": 0.9,
    "loop_ratio_aware": 0.9,
    "loop_ratio_mc_dropout_t8": 0.75,
    "enforcer_only_rss_mb": 60.0,
}
#: The fast path the targets are checked on: the fastest backend (issue 21).
FAST_MONITOR = "onnx-int8"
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
    out.update(bench_c_backend(automaton, bands, scores, overhead))
    try:
        import rtamt
    except ImportError:
        from deepguard.specs.tool import install_command

        out["rtamt"] = {"skipped": f"rtamt is not installed ({install_command('bench')})"}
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


def _stepper(step: Callable[..., Any]) -> Callable[[int, float], Any]:
    """``step`` as :func:`time_calls` calls it, with the benchmark's command and speed."""
    return lambda i, s: step(s, COMMAND, 8.0)


def bench_c_backend(automaton: Any, bands: Any, scores: list[float], overhead: float) -> dict:
    """The Python and the C backend through the same call, on ``scores`` and on a nominal
    trace (every step calm: nothing audited), interleaved."""
    from deepguard.enforcer import Enforcer
    from deepguard.enforcer.native import native_available

    why = native_available()
    if why is not None:
        return {"enforcer_c": {"skipped": why}}
    nominal = [0.01 + 0.002 * (i % 7) for i in range(len(scores))]
    out: dict[str, Any] = {}
    for trace, suffix in ((scores, ""), (nominal, "_nominal")):
        for backend in ("python", "c"):
            enforcer = Enforcer(automaton, bands=bands, backend=backend)
            call = _stepper(enforcer.step)
            time_calls(call, trace[:5000])  # warm up
            enforcer.reset()
            row = latency_stats(time_calls(call, trace), overhead)
            row["audited"] = enforcer.audit.last_seq
            out[f"enforcer{'_c' if backend == 'c' else ''}{suffix}"] = row
    return out


def bench_loop(
    steps: int, repeats: int, workdir: Path, threads: int, echo: Callable[[str], object] = print
) -> dict[str, Any]:
    """Guarded vs unguarded CarRacing loop speed (:mod:`bench_guard_loop`); saves the VAE
    monitor for the RSS row."""
    import numpy as np

    from deepguard.monitors import Monitor, make_detector
    from deepguard.specs import load_spec, shipped_spec_path
    from deepguard.testbed.data import CollectConfig, collect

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
    rows = loop_rows(workdir / "monitor", steps, repeats, monitor_backends(), echo)
    rows.update(threads=threads, setup_s=round(setup_s, 1))
    rows["monitor"] = "vae, 2 epochs on 400 expert frames (track 3)"
    return rows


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
    enf, loop = results["enforcer"], results["loop"]
    # the fast-path targets are read on FAST_MONITOR when it ran (a skipped row has no key)
    fast = FAST_MONITOR if f"vae/{FAST_MONITOR}" in results["monitors"] else "torch"
    vae = results["monitors"].get("vae" if fast == "torch" else f"vae/{fast}", {})
    figures = {
        "enforcer_median_us": enf.get("enforcer", {}).get("median_us"),
        "speedup_vs_rtamt": enf.get("speedup_vs_rtamt"),
        "c_backend_median_us": enf.get("enforcer_c_nominal", {}).get("median_us"),
        "monitor_p50_ms": vae.get("p50_ms"),
        "monitor_p99_ms": vae.get("p99_ms"),
        "loop_ratio_paper": loop.get(f"paper/{fast}", {}).get("ratio"),
        "loop_ratio_aware": loop.get(f"aware/{fast}", {}).get("ratio"),
        "loop_ratio_mc_dropout_t8": loop.get("mc_dropout_t8", {}).get("ratio"),
        "enforcer_only_rss_mb": results["rss"]["enforcer_only"].get("peak_rss_mb"),
    }
    checks = {}
    for key, value in figures.items():
        target = TARGETS[key]
        at_most = key.endswith(("_us", "_ms", "_mb"))  # times and memory: lower is better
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
            lambda: bench_loop(
                150 if quick else 300, 3 if quick else 5, Path(tmp), loop_threads, echo
            ),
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
