"""Write an automaton out as Graphviz DOT, Mermaid or JSON.

Edges between the same two states are merged and labelled with a compact description of
their input symbols, e.g. ``B2|B3`` or ``N; reengage; speed<=0.5``.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> dot = to_dot(compile_spec(load_spec(shipped_spec_path())))
>>> dot.splitlines()[0]
'digraph "deepguard-paper" {'
"""

from __future__ import annotations

import json
from collections import defaultdict

from .automaton import Automaton

FORMATS = ("dot", "json", "mermaid")


def _dimension_text(values: set, every: set, names: dict) -> str | None:
    if values == every:
        return None
    if values == {"none", "reengage"}:
        return "no takeover"
    return "|".join(names[v] for v in sorted(values, key=str))


def describe_symbols(automaton: Automaton, symbols: list[int]) -> str:
    """Compact text for a set of input symbols: for a one-signal guard by band, speed and human
    event; for several signals by the demanded levels (a product alphabet is too large to spell
    on an edge; the JSON export lists every symbol).

    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec, shipped_spec_path
    >>> a = compile_spec(load_spec(shipped_spec_path()))
    >>> describe_symbols(a, [i for i, s in enumerate(a.alphabet) if s.human == "takeover"])
    'takeover'
    """
    if len(automaton.signals) != 1:
        return _describe_by_demand(automaton, symbols)
    zones = automaton.signal_zones[0]
    value_names = {v: zones[v] for v in range(len(zones))} | {len(zones): "fault"}
    speeds = set(range(len(automaton.speed_cuts) + 1))
    by_rest: dict[tuple, set[int]] = defaultdict(set)
    for i in symbols:
        sym = automaton.alphabet[i]
        by_rest[(sym.speed, sym.human)].add(len(zones) if sym.fault else sym.bands[0])
    groups: dict[frozenset[int], list[tuple]] = defaultdict(list)
    for rest, values in by_rest.items():
        groups[frozenset(values)].append(rest)
    parts = []
    for values, rests in groups.items():
        speed = {r[0] for r in rests}
        human = {r[1] for r in rests}
        value_text = _dimension_text(set(values), set(value_names), value_names)
        speed_names = {z: automaton.describe_speed(z) or "moving" for z in speeds}
        if len(speed) * len(human) == len(rests):
            items = [
                value_text,
                _dimension_text(
                    human,
                    {"none", "takeover", "reengage"},
                    {"none": "no human event", "takeover": "takeover", "reengage": "reengage"},
                ),
                _dimension_text(speed, speeds, speed_names),
            ]
            parts.append("; ".join(i for i in items if i) or "any")
        else:
            for zone, event in sorted(rests, key=str):
                flags = [speed_names[zone]] + ([event] if event != "none" else [])
                parts.append("; ".join(([value_text] if value_text else []) + flags))
    return " / ".join(sorted(parts))


def _describe_by_demand(automaton: Automaton, symbols: list[int]) -> str:
    """A multi-signal edge label: the demanded levels and human events it covers, and how many
    symbols (the JSON export lists every symbol; a product alphabet is too large to spell on an
    edge)."""
    demand = automaton.demand
    names = ("none", *automaton.level_names)
    if len(symbols) == len(automaton.alphabet):
        return "any"
    asked = sorted({demand[i] for i in symbols})
    human = sorted({automaton.alphabet[i].human for i in symbols})
    text = "demand " + "|".join(names[d] for d in asked)
    if human != ["none", "reengage", "takeover"]:
        text += "; " + "|".join(human)
    return f"{text} ({len(symbols)} symbols)"


def _merged(automaton: Automaton) -> dict[tuple[str, str], list[int]]:
    merged: dict[tuple[str, str], list[int]] = defaultdict(list)
    for src, sym, dst, _edit, _reason in automaton.edges:
        merged[src, dst].append(sym)
    return merged


def _state_edit(automaton: Automaton) -> dict[str, str]:
    return {dst: edit.describe() for _src, _sym, dst, edit, _r in automaton.edges}


def to_dot(automaton: Automaton) -> str:
    """Graphviz DOT text; nodes show level and the edit output on entering them."""
    edits = _state_edit(automaton)
    lines = [f'digraph "{automaton.spec.name}" {{', "  rankdir=LR;", "  node [shape=box];"]
    colours = {0: "palegreen", 1: "khaki1", 2: "orange", 3: "tomato"}
    for info in automaton.states:
        colour = "lightblue" if info.mode == "manual" else colours[min(info.level, 3)]
        label = f"{info.name}\\nlevel {info.level}, {info.mode}\\n{edits.get(info.name, '')}"
        lines.append(f'  "{info.name}" [label="{label}", style=filled, fillcolor={colour}];')
    for (src, dst), syms in _merged(automaton).items():
        lines.append(f'  "{src}" -> "{dst}" [label="{describe_symbols(automaton, syms)}"];')
    lines.append("}")
    return "\n".join(lines) + "\n"


def to_mermaid(automaton: Automaton) -> str:
    """Mermaid ``stateDiagram-v2`` text."""

    def ident(name: str) -> str:
        return name.replace(".", "_")

    lines = ["stateDiagram-v2", f"  [*] --> {ident(automaton.initial)}"]
    for info in automaton.states:
        lines.append(f'  state "{info.name} (L{info.level})" as {ident(info.name)}')
    for (src, dst), syms in _merged(automaton).items():
        label = describe_symbols(automaton, syms).replace(":", " ")
        lines.append(f"  {ident(src)} --> {ident(dst)} : {label}")
    return "\n".join(lines) + "\n"


def to_json(automaton: Automaton) -> str:
    """JSON text: the full transition table (every state × symbol) with its hash."""
    body = automaton.to_dict()
    body["automaton_sha256"] = automaton.sha256()
    return json.dumps(body, indent=1) + "\n"


def export(automaton: Automaton, fmt: str) -> str:
    """Text of ``automaton`` in format ``fmt`` (one of :data:`FORMATS`)."""
    writers = {"dot": to_dot, "json": to_json, "mermaid": to_mermaid}
    if fmt not in writers:
        raise ValueError(f"unknown format {fmt!r}; choose from {', '.join(FORMATS)}")
    return writers[fmt](automaton)
