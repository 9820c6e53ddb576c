"""The ``deepguard`` command line (also ``python -m deepguard``).

Formal core: ``check``, ``compile``, ``schema``, ``mutate``. Monitors and testbed add their own
commands when their modules are installed (``deepguard monitor ...``, ``collect``, ``drive``...).
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from collections.abc import Sequence

from deepguard.specs import DeepGuardError, SpecError

#: Packages that contribute subcommands through ``register(subparsers)``.
PLUGINS = ("deepguard.monitors.cli", "deepguard.testbed.cli", "deepguard.testbed.evaluation_cli")

EXIT_OK, EXIT_VIOLATED, EXIT_INVALID = 0, 1, 2


def _load(path: str):  # noqa: ANN202 - returns a Spec
    from deepguard.specs import load_spec

    return load_spec(path)


def cmd_check(args: argparse.Namespace) -> int:
    """Prove the property catalogue on a spec; 0 = all proved, 1 = violated, 2 = invalid."""
    from deepguard.enforcer import compile_spec
    from deepguard.proofs import check, make_certificate

    spec = _load(args.spec)
    automaton = compile_spec(spec)
    report = check(automaton)
    if args.json:
        print(make_certificate(report).model_dump_json(indent=2))
    else:
        print(
            f"spec {report.spec_name} (sha256 {report.spec_sha256[:12]}): {report.states} states "
            f"({report.reachable} reachable) x {report.symbols} input symbols, automaton sha256 "
            f"{report.automaton_sha256[:12]}"
        )
        for result in report.results:
            print(result.render())
        n = len(report.results)
        if report.holds:
            print(f"all {n} properties proved")
        else:
            print(
                f"{len(report.violated)} of {n} properties violated: {', '.join(report.violated)}"
            )
    if args.certificate:
        make_certificate(report).write(args.certificate)
        print(f"certificate written to {args.certificate}", file=sys.stderr)
    return EXIT_OK if report.holds else EXIT_VIOLATED


def cmd_compile(args: argparse.Namespace) -> int:
    """Write the compiled automaton as DOT, JSON or Mermaid."""
    from deepguard.enforcer import compile_spec
    from deepguard.enforcer.export import export

    text = export(compile_spec(_load(args.spec)), args.format)
    if args.output:
        with open(args.output, "w", encoding="utf-8") as handle:
            handle.write(text)
    else:
        sys.stdout.write(text)
    return EXIT_OK


def cmd_schema(args: argparse.Namespace) -> int:
    """Print the JSON Schema of the spec language."""
    from deepguard.specs import json_schema

    print(json.dumps(json_schema(), indent=2))
    return EXIT_OK


def cmd_mutate(args: argparse.Namespace) -> int:
    """Mutation-test the checker on a spec's automaton; exit 1 unless the score is perfect."""
    from deepguard.enforcer import compile_spec
    from deepguard.proofs import run_mutation_campaign

    automaton = compile_spec(_load(args.spec))
    report = run_mutation_campaign(
        automaton, sample=args.sample, seed=args.seed, progress=not args.quiet
    )
    print(report.summary())
    for mutant in report.missed[:10]:
        print(f"missed: {mutant}")
    for mutant in report.false_alarm_examples[:10]:
        print(f"false alarm: {mutant}")
    return EXIT_OK if report.score == 1.0 and report.false_alarms == 0 else EXIT_VIOLATED


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    from deepguard import __version__

    parser = argparse.ArgumentParser(
        prog="deepguard",
        description="DeepGuard: verified runtime safety guards for DNN-driven vehicles",
    )
    parser.add_argument("--version", action="version", version=f"deepguard-rt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("check", help="prove the property catalogue on a spec")
    p.add_argument("spec", help="path of a guard spec (YAML)")
    p.add_argument("--certificate", metavar="FILE", help="write a JSON certificate")
    p.add_argument("--json", action="store_true", help="print the certificate instead of text")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("compile", help="compile a spec and write its automaton")
    p.add_argument("spec")
    p.add_argument("--format", choices=("dot", "json", "mermaid"), default="dot")
    p.add_argument("-o", "--output", metavar="FILE")
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("schema", help="print the JSON Schema of guard specs")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("mutate", help="mutation-test the checker on a spec's automaton")
    p.add_argument("spec")
    p.add_argument("--sample", type=int, default=None, help="random sample size (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_mutate)

    for name in PLUGINS:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:  # the plugin exists but something it needs is missing
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except SpecError as exc:
        for error in exc.errors:
            print(f"invalid spec: {error}", file=sys.stderr)
        return EXIT_INVALID
    except DeepGuardError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
