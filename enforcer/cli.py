"""``deepguard log summarize`` and ``deepguard bench``: the enforcer's command line (``bench``
runs the benchmark program ``benchmarks/bench_guard.py`` of the source checkout).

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
from pathlib import Path
from typing import Any

__all__ = ["bench_program", "cmd_bench", "cmd_log_summarize", "main", "register"]


def cmd_log_summarize(args: argparse.Namespace) -> int:
    """Print a run's interventions from audit files; exit 1 if records were lost or torn.

    Exit 0: a clean log; 1: sequence gaps, unreadable lines other than a torn last line (a
    crash can leave one; it never held an acknowledged record), or no audit record at all (not
    an audit log); 2: a file cannot be read or is no plain file (a FIFO, a device, a folder).
    ``--json`` prints strict JSON (NaN and infinities as strings); the text escapes control
    characters read from the file.
    """
    from .logsummary import audit_files, printable, render_summary, summarize_audit

    paths = [p for f in args.files for p in audit_files(f, backups=args.backups)]
    summary = summarize_audit(paths)
    if args.json:
        print(json.dumps(summary, indent=2, allow_nan=False))
    else:
        print(render_summary(summary))
    if summary["records"] == 0:
        names = printable(", ".join(str(p) for p in paths))
        print(
            f"error: no audit record in {names} ({summary['unreadable_lines']} unreadable "
            "line(s)): not an audit log",
            file=sys.stderr,
        )
        return 1
    lost = summary["gap_count"] or summary["backwards_count"] or summary["damaged_lines"]
    return 1 if lost else 0


#: The benchmark program ``deepguard bench`` runs (it uses every package, so it is no module of
#: one: it lives in the source checkout's ``benchmarks/`` folder).
BENCH_PROGRAM = Path("benchmarks") / "bench_guard.py"


def bench_program(start: Path | None = None) -> Path:
    """The benchmark program of ``deepguard bench``: ``benchmarks/bench_guard.py`` of the
    working directory, else of the source checkout this package runs from;
    :class:`~deepguard.specs.EnforcerError` when neither has it (an installed wheel holds no
    benchmarks).

    >>> bench_program().name
    'bench_guard.py'
    """
    roots = (start or Path.cwd(), Path(__file__).resolve().parents[1])
    for root in roots:
        if (root / BENCH_PROGRAM).is_file():
            return root / BENCH_PROGRAM
    from .errors import EnforcerError

    raise EnforcerError(
        f"deepguard bench runs {BENCH_PROGRAM} of a source checkout; none in "
        f"{', '.join(str(r) for r in roots)} (run it from the repository's root)"
    )


def cmd_bench(args: argparse.Namespace) -> int:
    """Run the benchmark program (:func:`bench_program`) with the command's options."""
    import subprocess

    options = ["--threads", str(args.threads), "--loop-threads", str(args.loop_threads)]
    options += ["--quick"] if args.quick else []
    options += ["--json", args.json] if args.json else []
    options += ["--detectors", *args.detectors] if args.detectors else []
    return subprocess.run([sys.executable, str(bench_program()), *options], check=False).returncode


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
