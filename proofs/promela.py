"""Promela export of a compiled guard, for an independent check with SPIN (issue 14).

The automaton becomes one Promela process, ``env``: a nondeterministic environment picks the
input symbol of every step (one ``d_step`` option per symbol, plus one per extra target of a
non-deterministic machine), the step looks the target and the edit up in the transition tables
and records, in one bit per property, whether that transition satisfies the property. Each
property SPIN decides is a named never claim ``[] ok_<property>`` on these bits (docs/spin.md
lists the encoding of every one).

The meaning of a symbol, a state and an edit enters only as plain data, read from
:func:`~deepguard.proofs.facts.guard_facts` (the facts the built-in checker decides from, for
v1 and v2 automata alike): per symbol nominal, anomalous, demanded level, top, danger, no-heal,
stopped, human event, fault, context (v2: the speed zone), its decisive signal alone at its top
band (and which levels protect what that signal decides) and its lower partners in the product
order (one band lower on one signal, or one speed zone lower); per state level, mode,
self-healing; per edit brakes, hand-over, identity, covers; the temporal part — which states
and transitions are reachable, which counters can overflow — is left to SPIN. Properties over
runs need bounded counters, each in a *group* of its own (chosen once, at the start, so that
the state spaces add up instead of multiplying): bounded healing (per self-healing episode its
anomalous steps 0..heal_bound+1 and the calm run 0..heal_forget since its last anomalous
step), bounded recovery (a window 0..R opened nondeterministically in a state of a recovering
level that does not self-heal, R its bound), recovery dwell (the level that acted and a counter
0..R), restrictiveness (one transition frozen, then a second run from NOMINAL compared with it
in the same context),
outcome safety (a run without takeover events). Reachability and deadlock freedom use three
walks over per-state tables of next states (forwards over the fault-free transitions,
backwards and forwards over all of them); embedded C prints each state the first time SPIN's
search enters it. The claim ``every`` watches all claims at once, each in its own group.
Determinism/totality, the nesting of the declared actions, the properties of the spec itself
(levels_restrict, absolute_floors, dwell_floor, measured_cuts) and decisive_signals' rule that
every requirement is decided by some decisive signal are structural: they are decided on the
transition list and the spec (:mod:`deepguard.proofs.spin`), not by SPIN.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> model = promela_model(compile_spec(load_spec(shipped_spec_path())))
>>> "never outcome_safety" in model.text, len(model.claims)
(True, 21)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from itertools import accumulate
from typing import NamedTuple

from deepguard.enforcer import IDENTITY, Automaton, Edit

from .facts import GuardFacts, guard_facts
from .promela_resume import (
    BEFORE,
    ESCALATION,
    ESCALATION_EXEMPT,
    RESUME_GLOBALS,
    RESUME_PROPERTIES,
    RESUME_STEP,
    manual_raises_level,
    resume_tables,
)
from .promela_text import (
    GLOBALS,
    GROUP_FORWARD,
    GROUPS,
    STEP,
    WALKS,
    claim,
    claim_every,
    constants,
    tables_text,
)

#: properties decided by SPIN through a never claim (the others: see module docstring)
LTL_PROPERTIES: tuple[str, ...] = (
    "transparency",
    "escalation_order",
    "no_deescalation_under_anomaly",
    "restrictiveness",
    "actions_applied",
    "level_response",
    "bounded_healing",
    "decisive_signals",
    "same_step_reaction",
    "fail_safe_fault",
    "handover_brakes",
    "bounded_recovery",
    "recovery_dwell",
    "handover_exit",
    "manual_only_by_takeover",
    "takeover_honoured",
    "reengage_safe",
    "safe_disengagement",
    "outcome_safety",
)
assert ESCALATION in STEP and BEFORE in STEP, "the resume pieces have their place in the step"
_MODES = {"auto": 0, "disengaged": 1, "manual": 2}
Table = tuple[str, Sequence[int]]
_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}


@dataclass(frozen=True)
class PromelaModel:
    """The model text and what is needed to read SPIN's answers back."""

    text: str
    claims: tuple[str, ...]
    states: tuple[str, ...]
    edits: tuple[Edit, ...]


class _Cells(NamedTuple):
    """The transition table as the model reads it: per (state, symbol) cell the first target
    as ``dst * n_edits + edit``, the number of targets, and where a non-deterministic cell's
    further targets lie in ``extra``."""

    edits: list[Edit]
    first_target: list[int]
    first_extra: list[int]
    count: list[int]
    extra: list[tuple[int, int]]


def _cells(automaton: Automaton, index: dict[str, int]) -> _Cells:
    n_sym = len(automaton.alphabet)
    edges = sorted(automaton.edges, key=lambda t: (index[t[0]], t[1]))
    edits = list(dict.fromkeys([IDENTITY, *(t[3] for t in edges)]))
    edit_index = {ed: i for i, ed in enumerate(edits)}
    size = len(index) * n_sym
    first_target, first_extra, count = [0] * size, [0] * size, [0] * size
    extra: list[tuple[int, int]] = []
    for src, sym, dst, edit, _ in edges:
        cell = index[src] * n_sym + sym
        target = (index[dst], edit_index[edit])
        if count[cell] == 0:
            first_target[cell] = target[0] * len(edits) + target[1]
        else:
            if count[cell] == 1:
                first_extra[cell] = len(extra)
            extra.append(target)
        count[cell] += 1
    return _Cells(edits, first_target, first_extra, count, extra)


def _symbol_tables(facts: GuardFacts, contexts: list[int]) -> dict[str, Table]:
    """The per-symbol tables (see :mod:`~deepguard.proofs.promela_text`)."""
    fx = facts.symbols
    lower: list[list[int]] = [[] for _ in fx]  # lower-band partners of each symbol
    for low, high in facts.band_pairs:
        lower[high].append(low)
    offsets = [0, *accumulate(len(x) for x in lower[:-1])]
    return {
        "T_nom": ("byte", [f.nominal for f in fx]),
        "T_anm": ("byte", [f.anomalous for f in fx]),
        "T_top": ("byte", [f.top for f in fx]),
        "T_dgr": ("byte", [f.danger for f in fx]),
        "T_nhl": ("byte", [f.no_heal for f in fx]),
        "T_dem": ("byte", [f.demand for f in fx]),
        "T_stp": ("byte", [f.stopped for f in fx]),
        "T_hum": ("byte", [_HUMAN[f.human] for f in fx]),
        "T_flt": ("byte", [f.fault for f in fx]),
        "T_ctx": ("byte", [contexts.index(f.context) for f in fx]),
        "T_dcs": ("byte", [bool(f.decisive) for f in fx]),
        "T_dpr": (
            "byte",
            [
                bool(f.decisive) and set(facts.decides[f.decisive]) <= facts.protects[n]
                for f in fx
                for n in range(facts.top + 1)
            ],
        ),
        "T_lon": ("byte", [len(x) for x in lower]),
        "T_lof": ("int", offsets),
        "T_low": ("short", [b for x in lower for b in x]),
    }


def _state_and_edit_tables(
    automaton: Automaton, facts: GuardFacts, cells: _Cells, contexts: list[int]
) -> dict[str, Table]:
    """The per-state, per-level, per-edit and per-cell tables."""
    fx, edits = facts.symbols, cells.edits
    example = {c: [f.context for f in fx].index(ctx) for c, ctx in enumerate(contexts)}
    return {
        "T_lvl": ("byte", [st.level for st in automaton.states]),
        "T_mdl": ("byte", [_MODES[st.mode] for st in automaton.states]),
        "T_hel": ("byte", [st.name in facts.heal_states for st in automaton.states]),
        "T_rcv": ("short", [facts.recover.get(n, 0) for n in range(facts.top + 1)]),
        "T_bok": ("byte", [ed.covers(facts.brake) for ed in edits]),
        "T_hov": ("byte", [ed.handover for ed in edits]),
        "T_idn": ("byte", [ed == IDENTITY for ed in edits]),
        "T_cvd": (
            "byte",
            [
                n > 0 and ed.covers(facts.declared(n, example[c]))
                for ed in edits
                for n in range(facts.top + 1)
                for c in range(len(contexts))
            ],
        ),
        "T_cov": ("byte", [x.covers(y) for x in edits for y in edits]),
        "T_cell": ("int", cells.first_target),
        "T_cnt": ("byte", [c ^ 1 for c in cells.count]),
        "T_first": ("int", cells.first_extra),
        "T_edst": ("short", [t[0] for t in cells.extra]),
        "T_eed": ("short", [t[1] for t in cells.extra]),
    }


def _environment(n_sym: int, most_targets: int, fill: list[str]) -> list[str]:
    """The ``env`` process up to its reachability walks: the group chosen once, the tables
    filled, then the walk (one option per symbol and per further target, the outcome group
    offering no takeover; choice and step are one atomic sequence, so SPIN stores no state
    between them)."""
    options = [
        f"     :: d_step {{ {'' if k == 0 else f'(T_cnt[s * NSYM + {x}] ^ 1) > {k} && '}"
        f"(G != GOUTCOME || T_hum[{x}] != HTAKE) -> a = {x}; k = {k} }}"
        for k in range(most_targets)
        for x in range(n_sym)
    ]
    return [
        "active proctype env() {",
        "  if",
        *(f"  :: G = {n}" for n in (*GROUPS.values(), *(g for _, g in WALKS.values()))),
        "  fi;",
        *fill,
        f"  if :: G >= {GROUP_FORWARD} -> ws = (G - {GROUP_FORWARD}) * NSTATES; goto reach"
        " :: else fi;",
        "walk:",
        "  do",
        "  :: stuck -> break",
        "  :: G == GRECOVERY && rc == OFF && T_mdl[s] == AUTO && !T_hel[s] &&"
        " T_rcv[T_lvl[s]] > 0 -> rb = T_rcv[T_lvl[s]]; rc = 0",  # rb first: the claim reads rc < rb
        "  :: G == GRESTRICT && fz == 0 -> fz = 1",
        "  :: !stuck -> atomic {",  # the state between choice and step is not stored
        "     if",
        *options,
        "     fi;",
        "     d_step { step() } }",
        "  od;",
        "  goto done;",
    ]


def promela_model(automaton: Automaton) -> PromelaModel:
    """The Promela model of ``automaton`` (total or not, deterministic or not); every
    per-symbol and per-spec fact is read from :func:`~deepguard.proofs.facts.guard_facts`.
    """
    names = [st.name for st in automaton.states]
    index = {n: i for i, n in enumerate(names)}
    cells = _cells(automaton, index)
    facts = guard_facts(automaton)
    contexts = sorted({f.context for f in facts.symbols})
    tables = (
        _symbol_tables(facts, contexts)
        | _state_and_edit_tables(automaton, facts, cells, contexts)
        | _walk_tables(automaton, facts, index)
    )
    ltl, step, globals = LTL_PROPERTIES, STEP, GLOBALS
    defines = constants(automaton, facts, names, len(cells.edits), len(contexts))
    if manual_raises_level(automaton):  # a resume: MANUAL keeping the car lowers no level
        step = step.replace(ESCALATION, ESCALATION_EXEMPT, 1)
    if facts.resume is not None:
        ltl = (*ltl, *RESUME_PROPERTIES)
        tables |= resume_tables(facts, cells.edits, contexts)
        defines.append(f"#define RESUME_AFTER {facts.resume.after}")
        step = step.replace(BEFORE, RESUME_STEP + BEFORE, 1)
        globals += RESUME_GLOBALS
    decls, fill = tables_text(tables)
    lines = [
        f"/* DeepGuard guard automaton, spec {automaton.spec.name!r} */",
        f"/* spec sha256 {automaton.spec.sha256()} */",
        f"/* automaton sha256 {automaton.sha256()} */",
        *defines,
        *decls,
        f"c_decl {{ static unsigned char dg_seen[{len(WALKS) * len(names)}]; }}",
        *(f"bit ok_{p} = 1;" for p in ltl if p != "bounded_recovery"),
        globals,
        step,
        *_environment(len(automaton.alphabet), max(cells.count, default=1), fill),
    ]
    lines += [*_walks(len(names)), "done: skip", "}"]
    lines.append(
        f"never reach {{ /* [] true over the reachability walks (groups "
        f"{', '.join(str(g) for _, g in WALKS.values())}) */\n"
        f"start: if :: G == 0 -> goto start :: G >= {GROUP_FORWARD} -> goto loop fi;\n"
        "loop: do :: skip od\n}"
    )
    lines += [claim(p) for p in ltl]
    lines.append(claim_every(ltl))
    text = "\n".join(lines) + "\n"
    return PromelaModel(
        text=text,
        claims=("reach", *ltl, "every"),
        states=tuple(names),
        edits=tuple(cells.edits),
    )


def _walk_tables(
    automaton: Automaton, facts: GuardFacts, index: dict[str, int]
) -> dict[str, Table]:
    """The links of the reachability walks (:data:`~.promela_text.WALKS`, in that order):
    forwards over the fault-free transitions, backwards, forwards over all transitions; per
    walk and state the number of distinct next states and their offset in ``T_wto``."""
    links: dict[str, list[set[int]]] = {tag: [set() for _ in index] for tag in WALKS}
    for src, sym, dst, _, _ in automaton.edges:
        if not facts.symbols[sym].fault:
            links["f"][index[src]].add(index[dst])
        links["g"][index[src]].add(index[dst])
        links["b"][index[dst]].add(index[src])
    rows = [sorted(targets) for tag in WALKS for targets in links[tag]]
    return {
        "T_wn": ("short", [len(row) for row in rows]),
        "T_wof": ("int", [0, *accumulate(len(row) for row in rows[:-1])]),
        "T_wto": ("short", [t for row in rows for t in row]),
    }


def _walks(n_states: int) -> list[str]:
    """The reachability walks: from NOMINAL, one next state of ``T_wto`` at a time; the first
    time SPIN's search enters a state, embedded C prints ``DGW <walk * NSTATES + state>``."""
    seen = "dg_seen[now.ws + now.s]"
    return [
        "reach:",
        "  do",
        "  :: T_wn[ws + s] == 0 -> break",
        "  :: T_wn[ws + s] > 0 ->",
        "     do :: q + 1 < T_wn[ws + s] -> q++ :: break od;",
        "     s = T_wto[T_wof[ws + s] + q]; q = 0;",
        f'     c_code {{ if (!{seen}) {{ {seen} = 1; printf("DGW %d\\n", now.ws + now.s); }} }}',
        "  od;",
    ]
