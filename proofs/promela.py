"""Promela export of a compiled guard, for an independent check with SPIN (issue 14).

The automaton becomes one Promela process, ``env``: a nondeterministic environment picks the
input symbol of every step (one ``d_step`` option per symbol, plus one per extra target of a
non-deterministic machine), the step looks the target and the edit up in the transition tables
and records, in one bit per property, whether that transition satisfies the property. Each
property of :data:`~deepguard.proofs.catalogue.CATALOGUE` is a named never claim ``[]
ok_<property>`` on these bits (docs/spin.md lists the encoding of every one).

The meaning of a symbol, a state and an edit enters only as plain data, read from
:func:`~deepguard.proofs.facts.guard_facts` (the facts the built-in checker decides from, for
v1 and v2 automata alike): per symbol nominal, anomalous, demanded level, top, danger, no-heal,
stopped, human event, fault, context (v2: the speed zone) and its lower-band partners; per
state level, mode, self-healing; per edit brakes, hand-over, identity, covers; the temporal
part — which states and transitions are reachable, which counters can overflow — is left to
SPIN. Properties over runs need bounded counters, each in a *group* of its own (chosen once, at
the start, so that the state spaces add up instead of multiplying): bounded healing (a counter
0..heal_bound+1), bounded recovery (a window 0..R opened nondeterministically in a state of a
recovering level, R its bound), recovery dwell (the level that acted and a counter 0..R),
restrictiveness (one transition frozen, then a second run from NOMINAL compared with it in the
same context), outcome safety (a run without takeover events). Reachability and deadlock
freedom use one labelled block per state, walked forwards and backwards; SPIN's *unreached
code* report names the states not reached. Determinism/totality and the nesting of the declared
actions are structural: they are decided on the transition list and the spec
(:mod:`deepguard.proofs.spin`), not by SPIN.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> model = promela_model(compile_spec(load_spec(shipped_spec_path())))
>>> "never outcome_safety" in model.text, len(model.claims)
(True, 17)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from deepguard.enforcer import IDENTITY, Automaton, Edit

from .facts import GuardFacts, guard_facts

#: properties decided by SPIN through an never claim (the others: see module docstring)
LTL_PROPERTIES: tuple[str, ...] = (
    "transparency",
    "escalation_order",
    "no_deescalation_under_anomaly",
    "restrictiveness",
    "actions_applied",
    "level_response",
    "bounded_healing",
    "same_step_reaction",
    "fail_safe_fault",
    "bounded_recovery",
    "recovery_dwell",
    "handover_exit",
    "manual_only_by_takeover",
    "takeover_honoured",
    "safe_disengagement",
    "outcome_safety",
)
#: the run groups (1 = the plain walk) and the group each ltl property is checked in
GROUPS = {"main": 1, "heal": 2, "recovery": 3, "dwell": 4, "restrict": 5, "outcome": 6}
PROPERTY_GROUP = {
    "bounded_healing": "heal",
    "bounded_recovery": "recovery",
    "recovery_dwell": "dwell",
    "restrictiveness": "restrict",
    "outcome_safety": "outcome",
}
_MODES = {"auto": 0, "disengaged": 1, "manual": 2}
_HUMAN = {"none": 0, "takeover": 1, "reengage": 2}
NONE = 255  # "no such state / zone" in the exported constants


@dataclass(frozen=True)
class PromelaModel:
    """The model text and what is needed to read SPIN's answers back."""

    text: str
    claims: tuple[str, ...]
    states: tuple[str, ...]
    edits: tuple[Edit, ...]
    forward_lines: dict[int, str]  # line of a state's forward block -> state name
    backward_lines: dict[int, str]


_C_TYPES = {"byte": "unsigned char", "short": "short", "int": "int"}
_CHUNK = 1000  # values per c_decl


def _tables(tables: dict[str, tuple[str, Sequence[int]]]) -> tuple[list[str], list[str]]:
    """Declarations of the hidden constant tables and the embedded C that fills them.

    The values are C initialisers (``c_decl``) copied into the hidden arrays by one ``c_code``
    statement: a C compiler reads a large initialiser in no time, whereas one Promela
    assignment per entry made ``pan.c`` too large to compile quickly for a v2 alphabet. SPIN's
    simulator does not run embedded C, so trails are replayed by ``pan -r`` (the verifier)."""
    decls = [f"hidden {kind} {name}[{max(len(v), 1)}];" for name, (kind, v) in tables.items()]
    init: list[str] = []
    copy = ["  c_code {"]
    for name, (kind, values) in tables.items():
        numbers = [str(int(x)) for x in values] or ["0"]
        for part, k in enumerate(range(0, len(numbers), _CHUNK)):  # SPIN bounds a c_decl
            chunk = numbers[k : k + _CHUNK]
            if all(x == "0" for x in chunk):
                continue  # a hidden array starts zeroed
            init.append(f"c_decl {{ static const {_C_TYPES[kind]} {name}_{part}[{len(chunk)}] = {{")
            init += [",".join(chunk[i : i + 100]) + "," for i in range(0, len(chunk), 100)]
            init.append("}; }")
            copy.append(f"    memcpy({name} + {k}, {name}_{part}, sizeof {name}_{part});")
    copy.append("  };")
    return decls + init, copy


_STEP = """
inline targets(cell, n) { n = T_cnt[cell] ^ 1 }

inline step() {
  ps = s;
  ix = ps * NSYM + a;
  targets(ix, n);
  if
  :: n > k && k == 0 -> s = T_cell[ix] / NEDITS; e = T_cell[ix] % NEDITS
  :: n > k && k > 0 -> ix = T_first[ix] + k - 1; s = T_edst[ix]; e = T_eed[ix]
  :: else -> stuck = 1
  fi;
  printf("DGSTEP %d %d %d %d %d\\n", ps, a, s, e, stuck);
  nominal = (T_nom[a] && T_hum[a] == HNONE);
  anom = (T_anm[a] && T_hum[a] != HTAKE);
  if
  :: stuck -> rec_stuck = (rc != OFF && nominal)
  :: else ->
    ok_transparency = !(ps == S_NOM && nominal) || (s == S_NOM && T_idn[e]);
    /* escalation order: the lower-band partners of a (the facts' band pairs) */
    maxlow = 0; q = 0;
    do
    :: q < T_lon[a] ->
       b = T_low[T_lof[a] + q];
       ix = ps * NSYM + b; targets(ix, n);
       if
       :: n > 0 && T_lvl[T_cell[ix] / NEDITS] > maxlow -> maxlow = T_lvl[T_cell[ix] / NEDITS]
       :: else
       fi;
       j = 1;
       do
       :: j < n -> if :: T_lvl[T_edst[T_first[ix] + j - 1]] > maxlow ->
                                maxlow = T_lvl[T_edst[T_first[ix] + j - 1]] :: else fi; j++
       :: else -> break
       od;
       q++
    :: else -> break
    od;
    ok_escalation_order = (T_lvl[s] >= maxlow);
    ok_no_deescalation_under_anomaly = T_mdl[ps] == MANUAL || !anom || T_lvl[s] >= T_lvl[ps];
    ok_actions_applied = T_lvl[s] == 0 || T_mdl[s] == MANUAL || T_hel[s] ||
        T_cvd[(e * NLVL1 + T_lvl[s]) * NCTX + T_ctx[a]];
    ok_level_response = T_mdl[ps] == MANUAL || T_hum[a] == HTAKE || T_lvl[s] >= T_dem[a];
    ok_same_step_reaction = T_mdl[ps] == MANUAL || !T_top[a] || T_hum[a] == HTAKE || T_bok[e];
    ok_fail_safe_fault = !T_flt[a] || T_mdl[s] == MANUAL || T_bok[e];
    ok_handover_exit = T_hum[a] != HNONE ||
        !((ps == S_DIS && s != S_DIS) || (ps == S_TOP && s != S_TOP && s != S_DIS));
    ok_manual_only_by_takeover = T_mdl[ps] == MANUAL || T_hum[a] == HTAKE || T_mdl[s] != MANUAL;
    ok_takeover_honoured = T_hum[a] != HTAKE || T_mdl[s] == MANUAL;
    ok_safe_disengagement = !SAFE_DIS || T_lvl[ps] != TOPLVL || T_mdl[ps] == MANUAL || !T_stp[a] ||
        T_hum[a] != HNONE || (T_hov[e] && T_bok[e]);
    ok_outcome_safety = T_stp[a] || !T_dgr[a] || T_hum[a] == HTAKE || T_bok[e];
    /* bounded healing: consecutive anomalous steps that end in self-healing states */
    if
    :: G == GHEAL ->
       if
       :: anom && T_hel[s] && T_mdl[ps] == MANUAL -> hr = 0
       :: anom && T_hel[s] && T_mdl[ps] != MANUAL -> if :: hr <= WARN_AFTER -> hr++ :: else fi
       :: else -> hr = 0
       fi;
       ok_bounded_healing = hr <= WARN_AFTER &&
           !(T_mdl[ps] != MANUAL && anom && T_nhl[a] && T_hel[s])
    :: else
    fi;
    /* bounded recovery: a window of nominal steps opened in a recovering level's state */
    if
    :: rc != OFF && nominal && s == S_NOM -> rc = OFF
    :: rc != OFF && nominal && s != S_NOM -> if :: rc < rb -> rc++ :: else fi
    :: else -> rc = OFF
    fi;
    /* recovery dwell: once a recovering level acts, calm steps before the level may drop */
    calm = (!T_anm[a] && !T_flt[a] && T_hum[a] != HTAKE);
    if
    :: G != GDWELL -> skip
    :: calm && dl != 0 ->
       dc++;
       if
       :: T_lvl[s] < dl -> ok_recovery_dwell = (dc >= T_rcv[dl]); dl = 0; dc = 0
       :: T_lvl[s] >= dl && dc >= T_rcv[dl] -> dl = 0; dc = 0
       :: else
       fi
    :: T_mdl[ps] != MANUAL && anom && T_mdl[s] == AUTO && T_rcv[T_lvl[s]] > 0 &&
       !(T_hel[s] && (T_lvl[ps] == 0 || T_hel[ps])) -> dl = T_lvl[s]; dc = 0
    :: else -> dl = 0; dc = 0
    fi;
    /* restrictiveness: compare with the frozen transition, or freeze this one */
    if
    :: fz == 2 && T_mdl[s] != MANUAL && T_ctx[a] == fc ->
       ok_restrictiveness = !(T_lvl[s] > fl && !T_cov[e * NEDITS + fe]) &&
                            !(T_lvl[s] < fl && !T_cov[fe * NEDITS + e])
    :: fz == 1 && T_mdl[s] != MANUAL ->
       fz = 2; fl = T_lvl[s]; fe = e; fc = T_ctx[a]; s = S_NOM; printf("DGRESTART\\n")
    :: fz == 1 && T_mdl[s] == MANUAL -> fz = 0
    :: else
    fi
  fi;
  a = 0; k = 0; n = 0; ps = 0; ix = 0; e = 0; b = 0; j = 0; q = 0; maxlow = 0; nominal = 0;
  anom = 0;
  calm = 0
}
"""


def _constants(
    automaton: Automaton, facts: GuardFacts, names: list[str], n_edits: int, n_ctx: int
) -> list[str]:
    index = {n: i for i, n in enumerate(names)}
    return [
        f"#define NSTATES {len(names)}",
        f"#define NSYM {len(automaton.alphabet)}",
        f"#define NEDITS {n_edits}",
        f"#define NLVL1 {facts.top + 1}",
        f"#define NCTX {n_ctx}",
        f"#define TOPLVL {facts.top}",
        f"#define S_NOM {index[automaton.initial]}",
        f"#define S_TOP {index.get(facts.top_state, NONE)}",
        f"#define S_DIS {index.get('DISENGAGED', NONE)}",
        f"#define WARN_AFTER {facts.heal_bound}",
        f"#define SAFE_DIS {int(facts.disengages)}",
        "#define AUTO 0",
        "#define MANUAL 2",
        "#define HNONE 0",
        "#define HTAKE 1",
        "#define OFF 65535",
        *(f"#define G{g.upper()} {n}" for g, n in GROUPS.items()),
    ]


_GLOBALS = """
short s = S_NOM;
byte G;
bit stuck, rec_stuck;
unsigned rc : 16 = OFF;
byte hr, dl, fz, fl, fe, fc;
short rb;
short dc;
short a, ps, e, b, j, q, maxlow;
byte k, n;
int ix;
bit nominal, anom, calm;
"""


def _claim(prop: str) -> str:
    """The never claim of ``prop`` (the negation of "its bit always holds"), in the run group
    it is checked in; other groups block the claim at once, so SPIN does not search them."""
    group = "G" + PROPERTY_GROUP.get(prop, "main").upper()
    if prop == "bounded_recovery":
        body = "(rc == OFF || rc < rb) && !rec_stuck"
    else:
        body = f"ok_{prop}"
    return (
        f"never {prop} {{ /* [] ({body}) */\n"
        f"start: if :: G == 0 -> goto start :: G == {group} -> goto watch fi;\n"
        f"watch: do :: !({body}) -> break :: else -> skip od\n}}"
    )


def promela_model(automaton: Automaton) -> PromelaModel:
    """The Promela model of a v1 or v2 ``automaton`` (total or not, deterministic or not);
    every per-symbol and per-spec fact is read from :func:`~deepguard.proofs.facts.guard_facts`.
    """
    names = [st.name for st in automaton.states]
    index = {n: i for i, n in enumerate(names)}
    n_sym = len(automaton.alphabet)
    edges = sorted(automaton.edges, key=lambda t: (index[t[0]], t[1]))
    edits = list(dict.fromkeys([IDENTITY, *(t[3] for t in edges)]))
    edit_index = {ed: i for i, ed in enumerate(edits)}
    # first target of each (state, symbol) cell as dst * n_edits + edit; further targets of a
    # non-deterministic machine in the extra-target lists; the count stored as count xor 1
    cells = len(names) * n_sym
    first_target, first, cnt = [0] * cells, [0] * cells, [0] * cells
    extra: list[tuple[int, int]] = []
    for src, sym, dst, edit, _ in edges:
        cell = index[src] * n_sym + sym
        target = (index[dst], edit_index[edit])
        if cnt[cell] == 0:
            first_target[cell] = target[0] * len(edits) + target[1]
        else:
            if cnt[cell] == 1:
                first[cell] = len(extra)
            extra.append(target)
        cnt[cell] += 1
    facts = guard_facts(automaton)
    fx = facts.symbols
    contexts = sorted({f.context for f in fx})
    ctx = [contexts.index(f.context) for f in fx]
    example = {c: ctx.index(c) for c in range(len(contexts))}  # a symbol per context
    lower: list[list[int]] = [[] for _ in range(n_sym)]  # lower-band partners of each symbol
    for low, high in facts.band_pairs:
        lower[high].append(low)
    offsets = [sum(len(x) for x in lower[:i]) for i in range(n_sym)]
    tables: dict[str, tuple[str, Sequence[int]]] = {
        "T_nom": ("byte", [f.nominal for f in fx]),
        "T_anm": ("byte", [f.anomalous for f in fx]),
        "T_top": ("byte", [f.top for f in fx]),
        "T_dgr": ("byte", [f.danger for f in fx]),
        "T_nhl": ("byte", [f.no_heal for f in fx]),
        "T_dem": ("byte", [f.demand for f in fx]),
        "T_stp": ("byte", [f.stopped for f in fx]),
        "T_hum": ("byte", [_HUMAN[f.human] for f in fx]),
        "T_flt": ("byte", [f.fault for f in fx]),
        "T_ctx": ("byte", ctx),
        "T_lon": ("byte", [len(x) for x in lower]),
        "T_lof": ("int", offsets),
        "T_low": ("short", [b for x in lower for b in x]),
        "T_lvl": ("byte", [st.level for st in automaton.states]),
        "T_mdl": ("byte", [_MODES[st.mode] for st in automaton.states]),
        "T_hel": ("byte", [".heal" in n for n in names]),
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
        "T_cell": ("int", first_target),
        "T_cnt": ("byte", [c ^ 1 for c in cnt]),
        "T_first": ("int", first),
        "T_edst": ("short", [t[0] for t in extra]),
        "T_eed": ("short", [t[1] for t in extra]),
    }
    decls, fill = _tables(tables)
    lines = [
        f"/* DeepGuard guard automaton, spec {automaton.spec.name!r} */",
        f"/* spec sha256 {automaton.spec.sha256()} */",
        f"/* automaton sha256 {automaton.sha256()} */",
        *_constants(automaton, facts, names, len(edits), len(contexts)),
        *decls,
        *(f"bit ok_{p} = 1;" for p in LTL_PROPERTIES if p != "bounded_recovery"),
        _GLOBALS,
        _STEP,
    ]
    most = max(cnt, default=1)
    # one option per symbol (and per extra target); the outcome group offers no takeover
    options = [
        f"     :: d_step {{ {'' if k == 0 else f'(T_cnt[s * NSYM + {x}] ^ 1) > {k} && '}"
        f"(G != GOUTCOME || T_hum[{x}] != HTAKE) -> a = {x}; k = {k} }}"
        for k in range(most)
        for x in range(n_sym)
    ]
    lines += [
        "active proctype env() {",
        "  if",
        *(f"  :: G = {n}" for n in (*GROUPS.values(), 7, 8)),
        "  fi;",
        *fill,
        "  if :: G == 7 -> goto fwd :: G == 8 -> goto bwd :: else fi;",
        "walk:",
        "  do",
        "  :: stuck -> break",
        "  :: G == GRECOVERY && rc == OFF && T_mdl[s] == AUTO && T_rcv[T_lvl[s]] > 0 ->"
        " rb = T_rcv[T_lvl[s]]; rc = 0",  # rb first: the claim reads rc < rb
        "  :: G == GRESTRICT && fz == 0 -> fz = 1",
        "  :: !stuck ->",
        "     if",
        *options,
        "     fi;",
        "     d_step { step() }",
        "  od;",
        "  goto done;",
    ]
    forward, backward = _reach_blocks(automaton, names, index, lines)  # by state index
    lines += ["done: skip", "}"]
    ltl = ("reach", *LTL_PROPERTIES)
    lines.append(
        "never reach { /* [] true over the forward and backward walks (groups 7, 8) */\n"
        "start: if :: G == 0 -> goto start :: G >= 7 -> goto loop fi;\n"
        "loop: do :: skip od\n}"
    )
    lines += [_claim(p) for p in LTL_PROPERTIES]
    text = "\n".join(lines) + "\n"
    marker_line = {
        line.split(":", 1)[0]: number for number, line in enumerate(text.splitlines(), 1)
    }
    forward = {marker_line[f"f{i}"]: name for i, name in forward.items()}
    backward = {marker_line[f"b{i}"]: name for i, name in backward.items()}
    return PromelaModel(
        text=text,
        claims=ltl,
        states=tuple(names),
        edits=tuple(edits),
        forward_lines=forward,
        backward_lines=backward,
    )


def _reach_blocks(
    automaton: Automaton, names: list[str], index: dict[str, int], lines: list[str]
) -> tuple[dict[int, str], dict[int, str]]:
    """Append one labelled block per state, walked forwards (``fwd``) and over the reversed
    transitions (``bwd``); return the line of each block's marker statement."""
    succ: dict[int, set[int]] = {i: set() for i in range(len(names))}
    pred: dict[int, set[int]] = {i: set() for i in range(len(names))}
    for src, _, dst, _, _ in automaton.edges:
        succ[index[src]].add(index[dst])
        pred[index[dst]].add(index[src])
    found: dict[str, dict[int, str]] = {"f": {}, "b": {}}
    start = index[automaton.initial]
    for tag, label, links in (("f", "fwd", succ), ("b", "bwd", pred)):
        lines.append(f"{label}: goto {tag}{start};")
        for i, name in enumerate(names):
            lines.append(f'{tag}{i}: printf("DG{tag.upper()} {i}\\n");')
            found[tag][i] = name
            if links[i]:
                lines.append("  if " + " ".join(f":: goto {tag}{t}" for t in sorted(links[i])))
                lines.append("  fi;")
            else:
                lines.append("  goto done;")
    return found["f"], found["b"]
