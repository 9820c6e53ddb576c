"""``deepguard log summarize`` and ``deepguard bench``: the enforcer's command line.

``register(subparsers)`` adds both commands to an argparse sub-parser set; the facade CLI
loads it as ``deepguard.enforcer.cli``. Nothing heavy is imported until a command runs.

>>> import argparse
>>> parser = argparse.ArgumentParser(prog="deepguard")
>>> _ = register(parser.add_subparsers(dest="command"))
>>> args = parser.parse_args(["log", "summarize", "audit.jsonl", "--json"])
>>> args.func.__name__, args.files, args.json
('cmd_log_summarize', ['audit.jsonl'], True)
>>> parser.parse_args(["bench", "--quick"]).func.__name__
'cmd_bench'
"""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

__all__ = ["cmd_bench", "cmd_log_summarize", "main", "register", "render_bench"]


def cmd_log_summarize(args: argparse.Namespace) -> int:
    """Print a run's interventions from audit files; exit 1 if records were lost or torn.

    Exit 0: a clean log; 1: sequence gaps, or unreadable lines other than a torn last line
    (a crash can leave one; it never held an acknowledged record); 2: a file cannot be read.
    """
    from .logsummary import audit_files, render_summary, summarize_audit

    paths = [p for f in args.files for p in audit_files(f, backups=args.backups)]
    summary = summarize_audit(paths)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(render_summary(summary))
    damaged = [t for t in summary["torn_lines"] if not t["final"]]
    return 1 if summary["gaps"] or summary["backwards"] or damaged else 0


def _fmt(row: dict[str, Any], *keys: str) -> str:
    if "skipped" in row or "error" in row:
        return row.get("skipped") or f"ERROR {row['error']}"
    return ", ".join(f"{k} {row[k]}" for k in keys if k in row)


def render_bench(results: dict[str, Any]) -> str:
    """The results as a side-by-side text report.

    >>> r = {"meta": {"machine": "x", "cpus": 2, "python": "3", "wall_s": 1.0},
    ...      "enforcer": {"skipped": "s"}, "monitors": {"skipped": "s"}, "loop": {"skipped": "s"},
    ...      "rss": {"skipped": "s"}, "checks": {}}
    >>> render_bench(r).splitlines()[0]
    'deepguard bench on x, 2 CPUs, Python 3 (1.0 s)'
    """
    m = results["meta"]
    out = [
        f"deepguard bench on {m['machine']}, {m['cpus']} CPUs, Python {m['python']} "
        f"({m.get('wall_s')} s)"
    ]
    enf = results["enforcer"]
    if "enforcer" in enf:
        stats = ("median_us", "p99_us", "mean_us", "audited")
        out.append(
            f"per-step latency (µs; clock overhead {enf['clock_overhead_ns']:.0f} ns subtracted):"
        )
        out.append(f"  Enforcer.step, in-memory audit   {_fmt(enf['enforcer'], *stats)}")
        out.append(f"  Enforcer.step, durable JSONL     {_fmt(enf['enforcer_jsonl'], *stats)}")
        out.append(f"  rtamt {enf['rtamt'].get('formula', '')}  {_fmt(enf['rtamt'], *stats)}")
        if "speedup_vs_rtamt" in enf:
            out.append(f"  speed-up vs rtamt: {enf['speedup_vs_rtamt']}x")
    else:
        out.append(f"enforcer: {_fmt(enf)}")
    mons = results["monitors"]
    out.append("Monitor.step (ms) and batched score_batch (frames/s):")
    if "skipped" in mons or "error" in mons:
        out.append(f"  {_fmt(mons)}")
    else:
        for name, row in mons.items():
            out.append(f"  {name:<10} {_fmt(row, 'p50_ms', 'p99_ms', 'batch_frames_per_s')}")
    loop = results["loop"]
    keys = ("unguarded_steps_per_s", "guarded_steps_per_s", "ratio", "ratio_median_of_pairs")
    out.append("loop (best of runs): " + _fmt(loop, *keys))
    rss = results["rss"]
    if "enforcer_only" in rss:
        out.append(
            "peak RSS: enforcer only " + _fmt(rss["enforcer_only"], "peak_rss_mb", "heavy_modules")
        )
        out.append("peak RSS: monitor + enforcer " + _fmt(rss["monitor_enforcer"], "peak_rss_mb"))
    else:
        out.append(f"peak RSS: {_fmt(rss)}")
    for key, check in results["checks"].items():
        verdict = {True: "met", False: "MISSED", None: "not measured"}[check["met"]]
        out.append(f"target {key}: {check['value']} (target {check['target']}) {verdict}")
    return "\n".join(out)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark rows side by side and print them (and write ``--json FILE``)."""
    from .bench import run_bench

    detectors = tuple(args.detectors) if args.detectors else None
    results = run_bench(
        quick=args.quick,
        detectors=detectors,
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


def register(subparsers: Any) -> None:
    """Add the ``log`` (``summarize``) and ``bench`` commands to ``subparsers``."""
    p = subparsers.add_parser("log", help="read audit logs written by the enforcer")
    sub = p.add_subparsers(dest="log_command", metavar="SUBCOMMAND", required=True)
    s = sub.add_parser("summarize", help="a run's interventions, hand-overs, faults and gaps")
    s.add_argument("files", nargs="+", metavar="FILE", help="audit JSON-lines file(s), in order")
    s.add_argument(
        "--backups", action="store_true", help="also read FILE.N ... FILE.1 (rotated), oldest first"
    )
    s.add_argument("--json", action="store_true", help="print the summary as JSON")
    s.set_defaults(func=cmd_log_summarize)

    b = subparsers.add_parser(
        "bench", help="enforcer vs rtamt, monitor latency, loop ratio, peak RSS (minutes)"
    )
    b.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    b.add_argument("--quick", action="store_true", help="fewer steps (a rough figure, ~1 min)")
    b.add_argument("--threads", type=int, default=2, help="torch threads, monitor rows (2)")
    b.add_argument("--loop-threads", type=int, default=1, help="torch threads, loop row (1)")
    b.add_argument("--detectors", nargs="*", metavar="NAME", help="monitor rows (default: all)")
    b.set_defaults(func=cmd_bench)


def main(argv: list[str] | None = None) -> int:
    """Run these commands without the facade (``python -m deepguard.enforcer.cli``)."""
    from deepguard.specs.tool import run_standalone

    return run_standalone(register, argv, prog="deepguard")


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
