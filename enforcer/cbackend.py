"""Optional ctypes binding of the generated C enforcer (:mod:`~deepguard.enforcer.codegen_c`).

:class:`CEnforcer` compiles the generated C99 source with the system C compiler into a shared
library (once per automaton, cached under the temporary folder by the automaton's sha256) and
steps it with the same signature as :meth:`deepguard.enforcer.Enforcer.step`: every signal's
verdict (a mapping, or the verdict alone for a one-signal guard); the command; the speed; the
human event. :meth:`CEnforcer.run` steps a whole batch inside C (the differential test's
driver).
:func:`c_compiler` says whether a compiler is present; without one the class cannot be built.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> if c_compiler():
...     guard = CEnforcer(compile_spec(load_spec(shipped_spec_path())))
...     assert guard.step("B3", (0.1, 0.7, 0.0), speed=8.0).command.throttle == 0.0
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from array import array
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from deepguard.specs import ResolvedBands

from .automaton import Automaton
from .codegen_c import BASENAME, generate_c
from .edits import Command
from .errors import EnforcerError
from .readers import MISSING, read_verdict
from .runtime import Decision, band_labels, signal_bands

_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}

#: the batch driver and timing loop compiled beside the generated enforcer (not part of the
#: deployable code): ``band[i * K + k]`` is step i's band of signal k (DG_SCORE: the band of
#: ``score[i * K + k]``)
_BATCH = """
#define _POSIX_C_SOURCE 199309L
#include <time.h>
#include "deepguard_guard.h"
#define DG_SCORE (-1000)
static void dg_bands(long i, const int *band, const double *score, int *b)
{
    int k;
    for (k = 0; k < DG_N_SIGNALS; ++k) {
        int z = band[i * DG_N_SIGNALS + k];
        b[k] = z == DG_SCORE ? dg_band_of_score(k, score[i * DG_N_SIGNALS + k]) : z;
    }
}
void dg_run(dg_guard *g, long n, const int *band, const double *score, const double *speed,
            const int *human, const double *cmd, unsigned short *state, unsigned short *edit,
            unsigned char *faulted, double *out)
{
    dg_decision d;
    int b[DG_N_SIGNALS];
    long i;
    for (i = 0; i < n; ++i) {
        dg_bands(i, band, score, b);
        dg_step(g, b, speed[i], human[i], cmd[3 * i], cmd[3 * i + 1], cmd[3 * i + 2], &d);
        state[i] = d.state;
        edit[i] = d.edit;
        faulted[i] = d.fault;
        out[3 * i] = d.steer;
        out[3 * i + 1] = d.throttle;
        out[3 * i + 2] = d.brake;
    }
}
double dg_bench(dg_guard *g, long n, long reps, const int *band, const double *score,
                const double *speed, const int *human, const double *cmd)
{
    dg_decision d;
    int b[DG_N_SIGNALS];
    volatile double sink = 0.0;
    struct timespec t0, t1;
    long r, i;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (r = 0; r < reps; ++r) {
        for (i = 0; i < n; ++i) {
            dg_bands(i, band, score, b);
            dg_step(g, b, speed[i], human[i], cmd[3 * i], cmd[3 * i + 1], cmd[3 * i + 2], &d);
            sink = d.throttle;
        }
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    (void)sink;
    return ((double)(t1.tv_sec - t0.tv_sec) * 1e9 + (double)(t1.tv_nsec - t0.tv_nsec))
           / ((double)n * (double)reps);
}
"""

#: a band code for :meth:`CEnforcer.run`: read the band of the step's score
SCORE = -1000

#: the warning flags the generated code must compile cleanly with
STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic")


def c_compiler() -> str | None:
    """Path of the system C compiler (``cc``, else ``gcc``), or None.

    >>> c_compiler() is None or os.path.exists(c_compiler())
    True
    """
    return shutil.which("cc") or shutil.which("gcc")


class _Guard(ctypes.Structure):
    _fields_ = [("state", ctypes.c_uint16), ("step", ctypes.c_uint32)]


class _Decision(ctypes.Structure):
    _fields_ = [
        ("step", ctypes.c_uint32),
        ("symbol", ctypes.c_uint32),
        ("values", ctypes.c_uint32),
        ("state", ctypes.c_uint16),
        ("edit", ctypes.c_uint16),
        ("level", ctypes.c_uint8),
        ("mode", ctypes.c_uint8),
        ("speed_zone", ctypes.c_uint8),
        ("fault", ctypes.c_uint8),
        ("intervened", ctypes.c_uint8),
        ("warning", ctypes.c_uint8),
        ("handover", ctypes.c_uint8),
        ("steer", ctypes.c_double),
        ("throttle", ctypes.c_double),
        ("brake", ctypes.c_double),
    ]


def build_library(
    automaton: Automaton,
    folder: str | os.PathLike[str] | None = None,
    bands: ResolvedBands | Mapping[str, ResolvedBands] | None = None,
) -> Path:
    """Generate, compile (strict flags, ``-O2``) and return the shared library's path."""
    cc = c_compiler()
    if cc is None:
        raise EnforcerError("no C compiler (cc/gcc) found for the C backend")
    header, source = generate_c(automaton, bands)
    drivers = {"dg_batch.c": _BATCH}
    digest = hashlib.sha256((header + source + "".join(drivers.values())).encode()).hexdigest()
    digest = digest[:16]
    where = Path(folder) if folder else Path(tempfile.gettempdir()) / "deepguard-c" / digest
    library = where / f"lib{BASENAME}.so"
    if library.exists():
        return library
    where.mkdir(parents=True, exist_ok=True)
    (where / f"{BASENAME}.h").write_text(header)
    (where / f"{BASENAME}.c").write_text(source)
    for name, text in drivers.items():
        (where / name).write_text(text)
    args = [cc, *STRICT_FLAGS, "-O2", "-fPIC", "-shared", "-o", str(library) + ".tmp"]
    done = subprocess.run(
        [*args, str(where / f"{BASENAME}.c"), *(str(where / n) for n in drivers), "-lm"],
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise EnforcerError(f"compiling the C enforcer failed: {done.stderr[-2000:]}")
    os.replace(str(library) + ".tmp", library)
    return library


class CEnforcer:
    """The generated C enforcer behind the :class:`~deepguard.enforcer.Enforcer` step API.

    Verdicts are read as the Python runtime reads them (a raw score's band is computed in C);
    decisions carry the transition's reason from the table, without the Python runtime's fault
    notes; no audit log is kept (the deployable C code has none).
    """

    def __init__(
        self,
        automaton: Automaton,
        bands: ResolvedBands | Mapping[str, ResolvedBands] | None = None,
        folder: str | os.PathLike[str] | None = None,
    ) -> None:
        self.automaton = automaton
        self._lib = ctypes.CDLL(str(build_library(automaton, folder, bands)))
        self._guard = _Guard()
        table = automaton.table
        self._edits = table.edits
        self._reasons = table.reasons
        self._states = automaton.states
        self._signals = automaton.signals
        self._signal_zones = automaton.signal_zones
        self._cuts = signal_bands(automaton, bands)
        self._fault_zones = tuple(s.fault_zone for s in automaton.spec.signals.values())
        lib = self._lib
        lib.dg_bench.restype = ctypes.c_double
        lib.dg_step.argtypes = [
            ctypes.POINTER(_Guard),
            ctypes.POINTER(ctypes.c_int),
            ctypes.c_double,
            ctypes.c_int,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.c_double,
            ctypes.POINTER(_Decision),
        ]
        lib.dg_band_of_score.argtypes = [ctypes.c_int, ctypes.c_double]
        lib.dg_band_of_score.restype = ctypes.c_int
        self._decision = _Decision()
        self._band_buffer = (ctypes.c_int * len(self._signals))()
        self._labels = band_labels(self._signals, self._signal_zones)
        lib.dg_init(ctypes.byref(self._guard))

    @property
    def state(self) -> str:
        """Name of the current state."""
        return self._states[self._guard.state].name

    def reset(self) -> None:
        """Back to the initial state, step counter 0."""
        self._lib.dg_init(ctypes.byref(self._guard))

    def _band(self, k: int, verdict: Any) -> int:
        """Signal ``k``'s band for the C step (-1: a fault of that signal)."""
        if type(verdict) is float:
            return int(self._lib.dg_band_of_score(k, verdict))
        band, note = read_verdict(verdict, self._signal_zones[k], self._cuts[k])
        return -1 if note else band

    def _bands(self, verdicts: Any) -> bool:
        """Fill the band buffer; True for a fault of the whole step (an unknown signal)."""
        if not isinstance(verdicts, Mapping):
            if len(self._signals) != 1:
                for k in range(len(self._signals)):
                    self._band_buffer[k] = -1
                return True
            verdicts = {self._signals[0]: verdicts}
        for k, name in enumerate(self._signals):
            self._band_buffer[k] = self._band(k, verdicts.get(name, MISSING))
        if all(k in self._signals for k in verdicts):
            return False
        for k, zone in enumerate(self._fault_zones):  # as the C step's own whole-step rule
            if self._band_buffer[k] <= zone:
                self._band_buffer[k] = -1
        return True

    def step(
        self,
        verdicts: Any,
        command: Sequence[float],
        speed: float,
        human: str = "none",
    ) -> Decision:
        """One control step in C; returns a :class:`~deepguard.enforcer.Decision`. Takes what
        :meth:`Enforcer.step <deepguard.enforcer.Enforcer.step>` takes."""
        whole_step_fault = self._bands(verdicts)
        steer, throttle, brake, speed_value = _numbers(command, speed)
        d = self._decision
        previous = self._guard.state
        symbol_human = _HUMAN.get(human, 3) if isinstance(human, str) else 3
        self._lib.dg_step(
            ctypes.byref(self._guard),
            self._band_buffer,
            speed_value,
            symbol_human,
            steer,
            throttle,
            brake,
            ctypes.byref(d),
        )
        info = self._states[d.state]
        return Decision(
            d.step,
            info.name,
            info.level,
            info.mode,
            self._labels[d.values],
            bool(d.fault) or whole_step_fault,
            Command(d.steer, d.throttle, d.brake),
            self._edits[d.edit],
            bool(d.intervened),
            self._reasons[previous][d.symbol],
        )

    def run(
        self,
        bands: Sequence[int],
        scores: Sequence[float],
        speeds: Sequence[float],
        humans: Sequence[int],
        commands: Sequence[float],
    ) -> tuple[array, array, array, array]:
        """Step a batch in C: per step the state, edit index, fault flag and O′ (flat, 3 per
        step). ``bands`` and ``scores`` hold one entry per signal and step (step i, signal k at
        ``i * K + k``); a band of :data:`SCORE` reads the band of the score, -1 (or another
        out-of-range band) is a fault of that signal; ``humans`` are codes (0 none, 1 takeover,
        2 reengage; another = fault)."""
        n = len(speeds)
        state, edit = array("H", bytes(2 * n)), array("H", bytes(2 * n))
        faulted, out = array("B", bytes(n)), array("d", bytes(8 * 3 * n))
        self._lib.dg_run(
            ctypes.byref(self._guard),
            ctypes.c_long(n),
            *self._keep_inputs(
                ("i", "d", "d", "i", "d"), (bands, scores, speeds, humans, commands)
            ),
            _pointer(state, ctypes.c_uint16),
            _pointer(edit, ctypes.c_uint16),
            _pointer(faulted, ctypes.c_uint8),
            _pointer(out, ctypes.c_double),
        )
        return state, edit, faulted, out

    def _keep_inputs(self, codes: Sequence[str], columns: Sequence[Any]) -> list:
        """ctypes views of ``columns`` as arrays of ``codes`` ("i": int, "d": double), the
        buffers kept alive on the guard until the next call."""
        kinds = {"i": ctypes.c_int, "d": ctypes.c_double}
        self._keep = [(array(code, values), kinds[code]) for code, values in zip(codes, columns)]
        return [_pointer(buf, kind) for buf, kind in self._keep]

    def bench(self, *batch: Sequence[Any], repeat: int = 1) -> float:
        """ns per step of the generated step timed *inside C* (``clock_gettime`` around a loop
        over pre-filled arrays, ``repeat`` passes, a volatile sink): ``batch`` as for
        :meth:`run`. The guard's state moves on."""
        inputs = self._keep_inputs(("i", "d", "d", "i", "d"), batch)
        n = len(batch[2])
        return float(
            self._lib.dg_bench(
                ctypes.byref(self._guard), ctypes.c_long(n), ctypes.c_long(repeat), *inputs
            )
        )


def _numbers(command: Sequence[float], speed: float) -> tuple[float, float, float, float]:
    """The command and speed as C doubles; anything unreadable becomes NaN (a fault in C)."""
    try:
        steer, throttle, brake = (float(x) for x in command)
    except (TypeError, ValueError):
        steer, throttle, brake = float("nan"), 0.0, 0.0  # C reads it as the fail-safe
    try:
        speed_value = float(speed)
    except (TypeError, ValueError):
        speed_value = float("nan")
    return steer, throttle, brake, speed_value


def _pointer(buf: array, kind: Any) -> Any:
    """A ctypes view of ``buf`` (None when empty)."""
    return (kind * len(buf)).from_buffer(buf) if len(buf) else None
