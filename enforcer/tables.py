"""The lookup tables the runtime steps: every signal's cut points in score units
(:func:`signal_bands`) and one cell per (state, symbol) with everything a step returns
(:func:`step_cells`), so that ``Enforcer.step`` walks no graph and builds no edit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from deepguard.specs import ResolvedBands

from .automaton import Automaton
from .errors import EnforcerError

__all__ = ["signal_bands", "step_cells"]


def signal_bands(
    automaton: Automaton, bands: Mapping[str, ResolvedBands] | ResolvedBands | None
) -> tuple[tuple[float, ...] | None, ...]:
    """Every signal's cut points in score units (``None``: band names and indices only).

    ``bands`` maps signal names to resolved cut points (a single :class:`ResolvedBands` for a
    one-signal guard); a signal on the ``error`` scale resolves itself. Raises
    :class:`EnforcerError` for bands of an unknown signal or with other zones than the spec's.

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> signal_bands(compile_spec(load_spec(shipped_spec_path())), None)
    ((0.05, 0.055, 0.059, 0.069),)
    """
    spec = automaton.spec
    names = spec.signal_names
    if isinstance(bands, ResolvedBands):
        if len(names) != 1:
            raise EnforcerError(f"one set of bands given for {len(names)} signals {names}")
        bands = {names[0]: bands}
    given = dict(bands or {})
    unknown = [n for n in given if n not in names]
    if unknown:
        raise EnforcerError(f"bands for unknown signal(s) {unknown}; the spec reads {names}")
    cuts: list[tuple[float, ...] | None] = []
    for name, signal in spec.signals.items():
        if name in given:
            if tuple(given[name].zones) != signal.zones:
                raise EnforcerError(
                    f"bands {tuple(given[name].zones)} do not match the zones {signal.zones} "
                    f"of signal {name!r}"
                )
            cuts.append(tuple(given[name].cuts))
        else:
            cuts.append(tuple(signal.resolve().cuts) if signal.scale == "error" else None)
    return tuple(cuts)


def step_cells(automaton: Automaton, table: Any) -> tuple[tuple[tuple[Any, ...], ...], ...]:
    """One cell per (state, symbol): next state, edit, intervened?, reason, the next state's
    name/level/mode, and the throttle cap / brake floor to apply (neutral bounds become
    infinite so that O passes exactly, even out of range)."""
    states = automaton.states
    return tuple(
        tuple(
            (
                nxt,
                table.edits[out],
                not table.edits[out].is_identity,
                why,
                states[nxt].name,
                states[nxt].level,
                states[nxt].mode,
                table.edits[out].max_throttle if table.edits[out].max_throttle < 1 else math.inf,
                table.edits[out].min_brake if table.edits[out].min_brake > 0 else -math.inf,
            )
            for nxt, out, why in zip(nxt_row, out_row, why_row)
        )
        for nxt_row, out_row, why_row in zip(table.next_state, table.output, table.reasons)
    )
