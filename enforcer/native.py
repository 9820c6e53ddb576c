"""``Enforcer(..., backend="c")``: the generated C enforcer compiled into a CPython extension.

:func:`native_stepper` generates the C enforcer of an automaton
(:func:`~deepguard.enforcer.codegen_c.generate_c`), compiles it with the extension of
:mod:`deepguard.enforcer.native_source` into one module (the system C compiler and Python's
headers; once per automaton, bands and interpreter, cached under the temporary folder by their
sha256) and returns its ``Stepper``, which the :class:`~deepguard.enforcer.Enforcer` steps
instead of its Python table. Well-formed raw scores are stepped without a Python frame; every
other input is read by the Python runtime's own readers (:func:`slow_reader`), so faults,
notes, the audit log and the hand-over fields are the Python runtime's.

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> if native_available():
...     guard = Enforcer(compile_spec(load_spec(shipped_spec_path())), backend="c")
...     assert guard.step(0.08, (0.1, 0.7, 0.0), 8.0).command.brake == 0.8
...     assert guard.step("B9", (0.1, 0.7, 0.0), 8.0).fault  # read as the Python runtime does
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import math
import os
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from deepguard.specs import ResolvedBands

from .automaton import Automaton
from .decision import Decision
from .edits import Command
from .errors import EnforcerError
from .native_source import EXTENSION
from .readers import MAX_NOTE_CHARS

if TYPE_CHECKING:  # pragma: no cover
    from .runtime import Enforcer

__all__ = ["native_available", "native_stepper", "slow_reader"]

#: What the extension is compiled with (it includes Python.h: not -pedantic).
EXTENSION_FLAGS = ("-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Werror")


def _python_include() -> Path:
    return Path(sysconfig.get_paths()["include"])


def native_available() -> str | None:
    """Why the C backend cannot be built here, or ``None`` when it can (a C compiler and
    Python's headers are needed).

    >>> native_available() is None or isinstance(native_available(), str)
    True
    """
    from .cbackend import c_compiler

    if c_compiler() is None:
        return "no C compiler (cc/gcc) found"
    if not (_python_include() / "Python.h").is_file():
        return f"no Python.h in {_python_include()} (install the Python development headers)"
    return None


def zone_speeds(speed_cuts: tuple[float, ...]) -> tuple[float, ...]:
    """One speed inside each speed zone (zone z: ``z`` cuts lie below it), for the C step.

    >>> zone_speeds((1.0, 5.0))
    (0.0, 1.0000000000000002, 5.000000000000001)
    """
    return (0.0, *(math.nextafter(cut, math.inf) for cut in speed_cuts))


def slow_reader(enforcer: Enforcer) -> Callable[..., tuple[Any, ...]]:
    """The Python runtime's reading of one step for the C step: per-signal band codes (-1: a
    fault, the whole-step rule applied), the command as floats (the fail-safe for a bad one), a
    speed inside the zone read, the human code and the fault note (bounded)."""
    radix = enforcer._radix
    speeds = zone_speeds(enforcer._speed_cuts)

    def read(verdicts: Any, command: Any, speed: Any, human: Any) -> tuple[Any, ...]:
        values, zone, h, (steer, throttle, brake), note = enforcer._read_step(
            verdicts, command, speed, human
        )
        codes = []
        for base in reversed(radix):
            digit = values % base
            codes.append(-1 if digit == base - 1 else digit)
            values //= base
        return (
            tuple(reversed(codes)),
            float(steer),
            float(throttle),
            float(brake),
            speeds[zone],
            h,
            note[:MAX_NOTE_CHARS],
        )

    return read


def _module_source(name: str) -> str:
    return EXTENSION.replace("{module}", name)


def build_extension(
    automaton: Automaton,
    bands: ResolvedBands | Mapping[str, ResolvedBands] | None = None,
    folder: str | os.PathLike[str] | None = None,
) -> tuple[str, Path]:
    """Compile the extension of ``automaton`` (cached); its module name and path."""
    from .cbackend import c_compiler
    from .codegen_c import BASENAME, generate_c

    why = native_available()
    if why is not None:
        raise EnforcerError(f"the C backend cannot be built: {why}")
    header, source = generate_c(automaton, bands)
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    key = "\0".join((header, source, EXTENSION, sys.version, suffix, str(_python_include())))
    digest = hashlib.sha256(key.encode()).hexdigest()[:16]
    name = f"_deepguard_guard_{digest}"
    where = Path(folder) if folder else Path(tempfile.gettempdir()) / "deepguard-c" / name
    library = where / f"{name}{suffix}"
    if library.exists():
        return name, library
    where.mkdir(parents=True, exist_ok=True)
    (where / f"{BASENAME}.h").write_text(header)
    (where / f"{BASENAME}.c").write_text(source)
    (where / f"{name}.c").write_text(_module_source(name))
    partial = where / f"{name}.{os.getpid()}.tmp"
    done = subprocess.run(
        [
            str(c_compiler()),
            *EXTENSION_FLAGS,
            f"-I{_python_include()}",
            f"-I{where}",
            "-o",
            str(partial),
            str(where / f"{BASENAME}.c"),
            str(where / f"{name}.c"),
            "-lm",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise EnforcerError(f"compiling the C backend failed: {done.stderr[-2000:]}")
    os.replace(partial, library)
    return name, library


def _load(name: str, library: Path) -> Any:
    if name in sys.modules:
        return sys.modules[name]
    loader = importlib.machinery.ExtensionFileLoader(name, str(library))
    spec = importlib.util.spec_from_file_location(name, library, loader=loader)
    if spec is None:  # pragma: no cover - a path with an extension suffix always has a spec
        raise EnforcerError(f"cannot load the C backend {library}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    sys.modules[name] = module
    return module


def _audit_call(audit: Any) -> Any:
    append = getattr(audit, "append", None)
    return append if callable(append) else None


def native_stepper(enforcer: Enforcer, bands: Any = None) -> Any:
    """The compiled ``Stepper`` of ``enforcer``'s automaton, wired to its audit log and its
    Python readers (module doc). Raises :class:`EnforcerError` when it cannot be built."""
    automaton = enforcer.automaton
    if (
        Decision.__basicsize__ != tuple.__basicsize__
        or Command.__basicsize__ != tuple.__basicsize__
    ):
        raise EnforcerError("Decision and Command must be plain NamedTuples for the C backend")
    name, library = build_extension(automaton, bands)
    module = _load(name, library)
    if module.AUTOMATON_SHA256 != automaton.sha256():
        raise EnforcerError(f"{library} was built for another automaton")
    table = automaton.table
    return module.Stepper(
        Decision,
        Command,
        enforcer._names,
        enforcer._levels,
        enforcer._modes,
        enforcer._labels,
        tuple(table.edits),
        tuple(tuple(row) for row in table.reasons),
        tuple(enforcer._signals),
        _audit_call(enforcer.audit),
        slow_reader(enforcer),
    )
