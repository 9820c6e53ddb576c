"""The ``deepguard`` command line (also ``python -m deepguard``).

Formal core: ``check``, ``compile``, ``schema``, ``mutate``. The plugins (:data:`PLUGINS`) add
theirs: ``deepguard monitor ...``, ``collect``, ``drive``, ``demo``, ``log``... On an install
without a plugin's extra its commands are listed as "(needs the ... extra)" and running one
prints the ``pip install`` line. Exit codes: 0 done / all proved, 1 a property is violated,
2 anything that went wrong (one line on stderr, never a traceback).

>>> main(["check", "no-such-spec.yaml"]) == EXIT_INVALID  # one line on stderr
True
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import sys
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, NoReturn

from deepguard.specs import DeepGuardError, SpecError
from deepguard.specs.tool import EXIT_INVALID, EXIT_OK, EXIT_VIOLATED, __version__, install_command
from deepguard.specs.tool import run_standalone as run_standalone  # plugins used it from here

if TYPE_CHECKING:
    from deepguard.specs import Spec

#: Modules that contribute subcommands through ``register(subparsers)``; one that does not
#: exist (not installed, or not written yet) is skipped.
PLUGINS = (
    "deepguard.monitors.cli",
    "deepguard.testbed.cli",
    "deepguard.testbed.udacity.cli",
    "deepguard.enforcer.cli",
)

#: The extra (:func:`install_hint`) a plugin's commands need; a plugin not named here runs on
#: the core install.
PLUGIN_EXTRAS = {
    "deepguard.monitors.cli": "monitors",
    "deepguard.testbed.cli": "testbed",
    "deepguard.testbed.udacity.cli": "udacity",
}
#: Commands that need less than their plugin's extra (training on a recording needs no
#: Socket.IO).
COMMAND_EXTRAS = {"train-udacity": "monitors"}

_MONITORS = ("numpy", "PIL", "scipy", "statsmodels", "torch", "tqdm")
#: The modules each extra installs (the import names of pyproject's optional dependencies).
EXTRA_MODULES: dict[str, tuple[str, ...]] = {
    "monitors": _MONITORS,
    "testbed": (*_MONITORS, "gymnasium", "Box2D", "matplotlib", "pandas", "sklearn"),
    "udacity": (*_MONITORS, "socketio", "engineio", "eventlet", "websocket"),
}


def install_hint(extra: str) -> str:
    """The command that installs ``extra`` here (:func:`~deepguard.specs.tool.install_command`:
    ``deepguard-rt`` is not on the package index, so from a checkout it is ``pip install -e``).

    >>> install_hint("testbed") in ('pip install -e ".[testbed]"', install_command("testbed"))
    True
    """
    return install_command(extra)


def missing_modules(extra: str) -> tuple[str, ...]:
    """The modules of ``extra`` that cannot be imported here (found without importing them).

    >>> missing_modules("no-such-extra")
    ()
    """
    missing = []
    for module in EXTRA_MODULES.get(extra, ()):
        if module in sys.modules:
            found = sys.modules[module] is not None
        else:
            try:
                found = importlib.util.find_spec(module) is not None
            except (ImportError, ValueError):  # an import hook refused it, or a broken entry
                found = False
        if not found:
            missing.append(module)
    return tuple(missing)


def extra_of_module(module: str) -> str:
    """The smallest extra that installs ``module`` (or a submodule's package); ``all`` if none.

    >>> extra_of_module("torch.nn"), extra_of_module("gymnasium"), extra_of_module("rtamt")
    ('monitors', 'testbed', 'all')
    """
    top = module.split(".")[0]
    for extra, modules in EXTRA_MODULES.items():
        if top in modules:
            return extra
    return "all"


def _load(ref: str) -> Spec:
    """The spec a command names: a shipped spec's name or a YAML file (``spec_source``)."""
    from deepguard.specs import load_spec, spec_source

    return load_spec(spec_source(ref))


def cmd_check(args: argparse.Namespace) -> int:
    """Prove the property catalogue on a spec; 0 = all proved, 1 = violated, 2 = invalid."""
    from deepguard.enforcer import compile_spec
    from deepguard.proofs import check, make_certificate
    from deepguard.proofs.checker import render_result

    spec = _load(args.spec)
    automaton = compile_spec(spec)
    if args.engine == "spin":
        from deepguard.proofs.spin import check_with_spin

        report = check_with_spin(automaton)
    else:
        report = check(automaton)
    if args.json:
        print(make_certificate(report, automaton).model_dump_json(indent=2))
    else:
        print(
            f"spec {report.spec_name} (sha256 {report.spec_sha256[:12]}): {report.states} states "
            f"({report.reachable} reachable) x {report.symbols} input symbols, automaton sha256 "
            f"{report.automaton_sha256[:12]}"
        )
        if spec.spec_version == 2:  # the terms the properties are worded in
            print(_spec_terms(spec))
        for result in report.results:
            print(render_result(result, spec))
        for warning in report.warnings:
            print(warning.render())
        n = len(report.results)
        if report.holds:
            print(f"all {n} properties proved")
        else:
            print(
                f"{len(report.violated)} of {n} properties violated: {', '.join(report.violated)}"
            )
    if args.certificate:
        make_certificate(report, automaton).write(args.certificate)
        print(f"certificate written to {args.certificate}", file=sys.stderr)
    return EXIT_OK if report.holds else EXIT_VIOLATED


def _spec_terms(spec: Spec) -> str:
    """A v2 spec's levels and signal bands, the words ``check`` states its properties in.

    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> print(_spec_terms(load_spec(shipped_spec_path("deepguard-aware"))))
    levels caution < ease < slow < stop; bands novelty N < B1 < B2, cte N < B1 < B2 < B3
    """
    levels = " < ".join(lv.name for lv in spec.levels)
    bands = ", ".join(f"{name} {' < '.join(s.zones)}" for name, s in spec.signals.items())
    return f"levels {levels}; bands {bands}"


def cmd_compile(args: argparse.Namespace) -> int:
    """Write the compiled automaton as DOT, JSON, Mermaid, Promela or C99 (``--out DIR``)."""
    from deepguard.enforcer import compile_spec
    from deepguard.enforcer.export import export

    spec = _load(args.spec)
    automaton = compile_spec(spec)
    if args.format == "c":
        from deepguard.enforcer.codegen_c import write_c

        if not args.out:
            raise DeepGuardError("--format c writes a header and a source: give --out DIR")
        header, source = write_c(automaton, args.out)  # absolute bands are compiled in
        print(f"wrote {header} and {source}")
        return EXIT_OK
    if args.format == "promela":
        from deepguard.proofs.promela import promela_model

        text = promela_model(automaton).text
    else:
        text = export(automaton, args.format)
    if args.out:
        from pathlib import Path

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        suffix = {"dot": "dot", "json": "json", "mermaid": "mmd", "promela": "pml"}[args.format]
        (out / f"model.{suffix}").write_text(text, encoding="utf-8")
        print(f"wrote {out / f'model.{suffix}'}")
    elif args.output:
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


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line (exit 2), like every CLI error."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_INVALID, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _needs_extra(command: str, extra: str) -> Callable[[argparse.Namespace], int]:
    """The handler of a command whose extra is missing: one line naming every missing module
    and the install command, exit 2."""

    def handler(args: argparse.Namespace) -> int:
        print(_needs_extra_line(command, extra), file=sys.stderr)
        return EXIT_INVALID

    return handler


def _needs_extra_line(command: str, extra: str) -> str:
    missing = ", ".join(missing_modules(extra)) or "some modules"
    return (
        f"deepguard {command}: needs the {extra} extra ({missing} not installed): "
        f"{install_hint(extra)}"
    )


def _parser_tree(parser: argparse.ArgumentParser, path: str) -> list[tuple[str, Any]]:
    """``parser`` and every sub-command parser below it, with their command paths."""
    found = [(path, parser)]
    for action in parser._actions:  # noqa: SLF001 - argparse has no public walk
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for name, child in action.choices.items():
                found += _parser_tree(child, f"{path} {name}")
    return found


def _require_extra(parser: argparse.ArgumentParser, command: str, extra: str) -> None:
    """Keep ``parser`` (and its sub-commands) whole — ``--help`` shows the real options and
    the install line — but make running it, or a usage error, print the install line."""
    for path, node in _parser_tree(parser, command):
        line = _needs_extra_line(path, extra)
        node.epilog = f"{node.epilog}\n\n{line}" if node.epilog else line
        node.set_defaults(takes_any_arguments=True)
        if node.get_default("func") is not None:
            node.set_defaults(func=_needs_extra(path, extra))

        def refuse(message: str, line: str = line) -> NoReturn:
            print(line, file=sys.stderr)
            raise SystemExit(EXIT_INVALID)

        node.error = refuse  # type: ignore[method-assign]


class _PluginCommands:
    """Stands in for the sub-parser set while a plugin registers: adds its commands, marking
    those whose extra (:data:`COMMAND_EXTRAS`, else the plugin's) is missing here."""

    def __init__(self, sub: Any, extra: str) -> None:
        self._sub, self._extra = sub, extra
        self.needing: list[tuple[str, str, argparse.ArgumentParser]] = []

    def add_parser(self, name: str, **kwargs: Any) -> argparse.ArgumentParser:
        needs = COMMAND_EXTRAS.get(name, self._extra)
        missing = bool(missing_modules(needs))
        if missing:
            kwargs["help"] = f"{kwargs.get('help') or ''} (needs the {needs} extra)".lstrip()
        parser = self._sub.add_parser(name, **kwargs)
        if missing:
            self.needing.append((name, needs, parser))
        return parser

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sub, name)


class _Scratch:
    """A sub-parser set that adds nothing: a plugin's registration tried out first."""

    def __init__(self) -> None:
        self._sub = _Parser().add_subparsers()

    def __getattr__(self, name: str) -> Any:
        return getattr(self._sub, name)


def _add_plugin(sub: Any, name: str) -> None:
    """Register plugin ``name``'s commands; a command whose extra is missing keeps its help but
    prints the install line when run (a plugin that needs its extra even to register: hidden).
    """
    extra = PLUGIN_EXTRAS.get(name)
    try:
        module = importlib.import_module(name)
        if extra is None:
            module.register(sub)
            return
        if missing_modules(extra):
            module.register(_Scratch())  # a registration that fails must add nothing
    except ModuleNotFoundError as exc:
        missing = exc.name or ""
        if missing == name or name.startswith(f"{missing}."):
            return  # the plugin itself is not there
        if extra is not None and missing.split(".")[0] in EXTRA_MODULES[extra]:
            return  # it needs its extra even to register: hidden
        raise
    commands = _PluginCommands(sub, extra)
    module.register(commands)
    for command, needs, parser in commands.needing:
        _require_extra(parser, command, needs)


_SPEC_HELP = (
    "a shipped spec (deepguard, deepguard-calibrated, deepguard-aware) or the path of a spec "
    "YAML file"
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = _Parser(
        prog="deepguard",
        description="DeepGuard: verified runtime safety guards for DNN-driven vehicles",
    )
    parser.add_argument("--version", action="version", version=f"deepguard-rt {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True

    p = sub.add_parser("check", help="prove the property catalogue on a spec")
    p.add_argument("spec", help=_SPEC_HELP)
    p.add_argument("--certificate", metavar="FILE", help="write a JSON certificate")
    p.add_argument("--json", action="store_true", help="print the certificate instead of text")
    p.add_argument(
        "--engine",
        choices=("builtin", "spin"),
        default="builtin",
        help="decision procedure: the built-in checker, or SPIN (Debian's spin package)",
    )
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("compile", help="compile a spec and write its automaton")
    p.add_argument("spec", help=_SPEC_HELP)
    p.add_argument("--format", choices=("dot", "json", "mermaid", "promela", "c"), default="dot")
    p.add_argument("-o", "--output", metavar="FILE")
    p.add_argument("--out", metavar="DIR", help="folder to write into (required for --format c)")
    p.set_defaults(func=cmd_compile)

    p = sub.add_parser("schema", help="print the JSON Schema of guard specs")
    p.set_defaults(func=cmd_schema)

    p = sub.add_parser("mutate", help="mutation-test the checker on a spec's automaton")
    p.add_argument("spec", help=_SPEC_HELP)
    p.add_argument("--sample", type=int, default=None, help="random sample size (default: all)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_mutate)

    for name in PLUGINS:
        _add_plugin(sub, name)
    return parser


def _first_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0]}" if lines else type(exc).__name__


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script: the command's exit code (2 for any error)."""
    try:
        parser = build_parser()
        args, unknown = parser.parse_known_args(argv)
        if unknown and not getattr(args, "takes_any_arguments", False):
            parser.error(f"unrecognized arguments: {' '.join(unknown)}")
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
    except ModuleNotFoundError as exc:
        extra = extra_of_module(exc.name or "")
        print(f"error: {exc.name} is not installed: {install_hint(extra)}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as exc:  # a file that cannot be read or written
        print(f"error: {exc}", file=sys.stderr)
        return EXIT_INVALID
    except Exception as exc:  # noqa: BLE001 - last resort: a traceback would read as exit 1
        print(f"error: unexpected {_first_line(exc)}", file=sys.stderr)
        return EXIT_INVALID


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
