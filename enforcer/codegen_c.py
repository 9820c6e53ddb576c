"""C99 code generation: the compiled guard as a self-contained, table-driven C enforcer.

:func:`generate_c` returns a header and a source file: the transition table as constant
arrays, one step in constant time (a few comparisons and two table reads per step; no
allocation, no recursion, no loop but the score-to-band and speed-zone searches), and the
spec's and the automaton's sha256 embedded. The step has the semantics of
:meth:`deepguard.enforcer.Enforcer.step` on bands: one band per signal (an index out of range
is a fault *of that signal*; ``dg_band_of_score`` turns a raw score into its band, -1 for a
non-finite score or a signal without cut points), the speed (bisected into its speed zone;
NaN, infinite or negative is a whole-step fault and counts as the fastest zone), the human
event (another value is a whole-step fault, read as none) and the command (non-finite: the
fail-safe ``(0, 0, 1)`` and a whole-step fault). On a whole-step fault every signal is read as
the more restrictive of its band and its fault band. The symbol is the mixed-radix index of
docs/formal-model.md §7; next state, edit and O′ come from constant tables, O′ with the same
double operations in the same order as the Python runtime (a throttle cap and a brake floor,
infinite when neutral; constants written as hexadecimal floats), so it is bit-identical
(``tests/test_codegen_c.py`` drives both).

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> header, source = generate_c(compile_spec(load_spec(shipped_spec_path())))
>>> "void dg_step(" in header and "dg_next" in source and "#define DG_N_SIGNALS 1" in header
True
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from deepguard.specs import ResolvedBands

from .automaton import Automaton
from .c_templates import HEADER, SOURCE
from .errors import EnforcerError
from .runtime import signal_bands

_MODES = {"auto": 0, "disengaged": 1, "manual": 2}

#: the base name of the generated files (``deepguard_guard.h`` / ``deepguard_guard.c``)
BASENAME = "deepguard_guard"


def _double(value: float) -> str:
    """A C99 literal with exactly this double's bits (hexadecimal float, or an infinity)."""
    if value == float("inf"):
        return "INFINITY"
    if value == float("-inf"):
        return "-INFINITY"
    return float(value).hex()


def _rows(rows: tuple[tuple[int, ...], ...]) -> str:
    return ",\n".join("    {" + ", ".join(map(str, row)) + "}" for row in rows)


def _strings(names: tuple[str, ...] | list[str]) -> str:
    return ", ".join('"' + n.replace("\\", "\\\\").replace('"', '\\"') + '"' for n in names)


def _table_fields(automaton: Automaton) -> dict[str, object]:
    """The format fields of the identity, sizes, the edit and state tables and the state
    names."""
    table = automaton.table
    edits = table.edits
    spec = automaton.spec
    return {
        "spec_name": spec.name.replace("*/", "* /"),
        "spec_sha": spec.sha256(),
        "auto_sha": automaton.sha256(),
        "basename": BASENAME,
        "n_states": len(automaton.states),
        "n_symbols": len(automaton.alphabet),
        "n_edits": len(edits),
        "initial": automaton.state_index(automaton.initial),
        "caps": ", ".join(
            _double(e.max_throttle if e.max_throttle < 1 else float("inf")) for e in edits
        ),
        "floors": ", ".join(
            _double(e.min_brake if e.min_brake > 0 else float("-inf")) for e in edits
        ),
        "warnings": ", ".join(str(int(e.warning)) for e in edits),
        "handovers": ", ".join(str(int(e.handover)) for e in edits),
        "intervenes": ", ".join(str(int(not e.is_identity)) for e in edits),
        "levels": ", ".join(str(s.level) for s in automaton.states),
        "modes": ", ".join(str(_MODES[s.mode]) for s in automaton.states),
        "next_rows": _rows(table.next_state),
        "out_rows": _rows(table.output),
        "state_names": _strings([s.name for s in automaton.states]),
    }


def generate_c(
    automaton: Automaton, bands: ResolvedBands | Mapping[str, ResolvedBands] | None = None
) -> tuple[str, str]:
    """``(header, source)`` of the C enforcer of ``automaton`` (total, deterministic).

    ``bands`` gives the score cut points of ``dg_band_of_score`` as for
    :class:`~deepguard.enforcer.Enforcer` (per signal; one :class:`ResolvedBands` for a
    one-signal guard; an ``error``-scale signal resolves itself, a ``far`` one without bands
    takes bands only). Raises :class:`~deepguard.specs.EnforcerError` for a machine that is not
    total and deterministic, or for bands that do not match the spec.
    """
    a = automaton
    edits = a.table.edits
    cuts = signal_bands(a, bands)
    flat = [c for cs in cuts for c in cs or ()]
    starts = [sum(len(cs or ()) for cs in cuts[:i]) for i in range(len(cuts))]
    if len(a.states) > 65535 or len(edits) > 65535:
        raise EnforcerError("the C tables hold at most 65535 states and edits")
    fields = {
        **_table_fields(a),
        "spec_version": a.spec.spec_version,
        "n_signals": len(a.signals),
        "n_speeds": len(a.speed_cuts) + 1,
        "n_bands": ", ".join(str(len(z)) for z in a.signal_zones),
        "cut_start": ", ".join(map(str, starts)),
        "n_cuts": ", ".join(str(len(cs or ())) for cs in cuts),
        "n_cuts_array": max(len(flat), 1),
        "cuts": ", ".join(_double(c) for c in flat) or "0.0",
        "fault_bands": ", ".join(str(s.fault_zone) for s in a.spec.signals.values()),
        "speed_cuts": ", ".join(_double(c) for c in a.speed_cuts),
        "signal_names": _strings(list(a.signals)),
    }
    return HEADER.format(**fields), SOURCE.format(**fields)


def write_c(
    automaton: Automaton,
    out_dir: str | os.PathLike[str],
    bands: ResolvedBands | Mapping[str, ResolvedBands] | None = None,
) -> tuple[Path, Path]:
    """Write ``deepguard_guard.h`` and ``deepguard_guard.c`` into ``out_dir``; return the paths.

    >>> import tempfile
    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> with tempfile.TemporaryDirectory() as tmp:
    ...     [p.name for p in write_c(compile_spec(load_spec(shipped_spec_path())), tmp)]
    ['deepguard_guard.h', 'deepguard_guard.c']
    """
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    header, source = generate_c(automaton, bands)
    paths = (folder / f"{BASENAME}.h", folder / f"{BASENAME}.c")
    paths[0].write_text(header)
    paths[1].write_text(source)
    return paths
