"""The text pieces of the Promela model (:mod:`deepguard.proofs.promela` assembles them).

The model's constant tables, one entry per symbol, state or edit (``hidden`` arrays, filled
from C initialisers), are named ``T_<what>``:

=========  ======================================================================
table      one entry per … : value
=========  ======================================================================
T_nom      symbol: nominal (every signal N, no fault)
T_anm      symbol: anomalous (some level demanded)
T_top      symbol: demands the top level
T_dgr      symbol: danger (top demanded or a fault)
T_nhl      symbol: no self-healing allowed (the first level's ``heal_unless``)
T_dem      symbol: the demanded level
T_stp      symbol: stopped
T_hum      symbol: human event (0 none, 1 takeover, 2 reengage)
T_flt      symbol: some signal faulted
T_ctx      symbol: its context (speed zone) index
T_dcs      symbol: a decisive signal alone at its top band (every other signal N)
T_dpr      symbol x level: the level protects every requirement that signal decides
T_lon/lof  symbol: number / offset of its lower partners in T_low
T_low      the lower partners (one signal one band lower, or the speed one zone lower)
T_lvl      state: level
T_mdl      state: mode (0 auto, 1 disengaged, 2 manual)
T_hel      state: a self-healing state of the first level
T_rcv      level: recovery bound (0: latched or top)
T_bok      edit: brakes (covers the brake edit)
T_hov      edit: requests the hand-over
T_idn      edit: the identity
T_cvd      edit x level x context: covers the level's declared edit there
T_cov      edit x edit: the first covers the second
T_cell     state x symbol: first target * NEDITS + its edit
T_cnt      state x symbol: number of targets xor 1 (1 = exactly one)
T_first    state x symbol: offset of the further targets in T_edst / T_eed
T_edst     further targets of a non-deterministic cell: target state
T_eed      further targets: edit
T_wn       walk x state: number of next states in the walk (distinct targets / sources)
T_wof      walk x state: their offset in T_wto
T_wto      the next states of the reachability walks
=========  ======================================================================

>>> "inline step()" in STEP and "never x" in claim("x")
True
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

#: the run groups (1 = the plain walk) and the group each ltl property is checked in
GROUPS = {"main": 1, "heal": 2, "recovery": 3, "dwell": 4, "restrict": 5, "outcome": 6}
#: the three reachability walks (tag: label, group): forwards from NOMINAL over the fault-free
#: transitions, backwards over all transitions, forwards over all transitions
WALKS = {"f": ("fwd", 7), "b": ("bwd", 8), "g": ("fwdall", 9)}
GROUP_FORWARD = min(group for _, group in WALKS.values())
PROPERTY_GROUP = {
    "bounded_healing": "heal",
    "bounded_recovery": "recovery",
    "recovery_dwell": "dwell",
    "restrictiveness": "restrict",
    "outcome_safety": "outcome",
}
NONE = -1  # "no such state" in the exported constants (no state index is negative)

_C_TYPES = {"byte": "unsigned char", "short": "short", "int": "int"}
_CHUNK = 1000  # values per c_decl


def tables_text(tables: dict[str, tuple[str, Sequence[int]]]) -> tuple[list[str], list[str]]:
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


STEP = """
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
  calm = (!T_anm[a] && !T_flt[a] && T_hum[a] != HTAKE);
  if
  :: stuck -> rec_stuck = (rc != OFF && nominal)
  :: else ->
    ok_transparency = !(ps == S_NOM && nominal) || (s == S_NOM && T_idn[e]);
    /* escalation order: the lower partners of a (the facts' band and speed pairs) */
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
    ok_decisive_signals = T_mdl[ps] == MANUAL || !T_dcs[a] ||
        (T_bok[e] && T_dpr[a * NLVL1 + T_lvl[s]]);
    ok_same_step_reaction = T_mdl[ps] == MANUAL || !T_top[a] || T_hum[a] == HTAKE || T_bok[e];
    ok_fail_safe_fault = !T_flt[a] || T_mdl[s] == MANUAL || T_bok[e];
    ok_handover_brakes = T_stp[a] || !T_hov[e] || T_bok[e];
    ok_handover_exit = !(ps == S_DIS && T_hum[a] == HNONE && s != S_DIS) &&
        !(ps == S_TOP && ps != S_DIS && s != S_TOP && s != S_DIS && T_mdl[s] != MANUAL);
    ok_manual_only_by_takeover = T_mdl[ps] == MANUAL || T_hum[a] == HTAKE || T_mdl[s] != MANUAL;
    ok_takeover_honoured = T_hum[a] != HTAKE || T_mdl[s] == MANUAL;
    ok_reengage_safe = T_mdl[ps] != MANUAL || T_mdl[s] == MANUAL ||
        (T_hum[a] == HREENG && T_lvl[s] >= T_dem[a]);
    ok_safe_disengagement = !SAFE_DIS || T_lvl[ps] != TOPLVL || T_mdl[ps] == MANUAL || !T_stp[a] ||
        T_hum[a] != HNONE || (T_hov[e] && T_bok[e]);
    ok_outcome_safety = T_stp[a] || !T_dgr[a] || T_hum[a] == HTAKE || T_bok[e];
    /* bounded healing: he = in an episode (entered only from NOMINAL; hc: its anomalous steps
       that end in self-healing states), hf = the calm run cr since the episode's last
       anomalous step is known (an anomalous step between self-healing states also starts it) */
    if
    :: G == GHEAL ->
       ok_bounded_healing = !(T_mdl[ps] != MANUAL && anom && T_nhl[a] && T_hel[s]);
       heal = (T_hel[s] && T_hum[a] != HTAKE);
       if
       :: heal && !T_hel[ps] ->
          ok_bounded_healing = ok_bounded_healing && ps == S_NOM;
          he = 1; hf = 1; hc = anom; cr = calm
       :: heal && T_hel[ps] && anom ->
          hf = 1; cr = 0; if :: he && hc <= WARN_AFTER -> hc++ :: else fi
       :: heal && T_hel[ps] && !anom -> if :: hf && calm && cr < HEAL_FORGET -> cr++ :: else fi
       :: else ->
          ok_bounded_healing = ok_bounded_healing && !(hf && T_hel[ps] && !anom &&
              T_hum[a] != HTAKE && T_lvl[s] == 0 && T_mdl[s] != MANUAL && cr + calm < HEAL_FORGET);
          he = 0; hf = 0; hc = 0; cr = 0
       fi;
       ok_bounded_healing = ok_bounded_healing && !(he && hc > WARN_AFTER)
    :: else
    fi;
    /* bounded recovery: a window of nominal steps opened in a recovering level's state */
    if
    :: rc != OFF && nominal && s == S_NOM -> rc = OFF
    :: rc != OFF && nominal && s != S_NOM -> if :: rc < rb -> rc++ :: else fi
    :: else -> rc = OFF
    fi;
    /* recovery dwell: once a recovering level acts, calm steps before the level may drop */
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
  anom = 0; calm = 0; heal = 0
}
"""


def constants(automaton: Any, facts: Any, names: list[str], n_edits: int, n_ctx: int) -> list[str]:
    """The ``#define`` lines: sizes, the special states, the groups."""
    index = {n: i for i, n in enumerate(names)}
    return [
        f"#define NSTATES {len(names)}",
        f"#define NSYM {len(automaton.alphabet)}",
        f"#define NEDITS {n_edits}",
        f"#define NLVL1 {facts.top + 1}",
        f"#define NCTX {n_ctx}",
        f"#define TOPLVL {facts.top}",
        f"#define S_NOM {index[automaton.initial]}",
        f"#define S_TOP ({index.get(facts.top_state, NONE)})",
        f"#define S_DIS ({index.get('DISENGAGED', NONE)})",
        f"#define WARN_AFTER {facts.heal_bound}",
        f"#define HEAL_FORGET {facts.heal_forget}",
        f"#define SAFE_DIS {int(facts.disengages)}",
        "#define AUTO 0",
        "#define MANUAL 2",
        "#define HNONE 0",
        "#define HTAKE 1",
        "#define HREENG 2",
        "#define OFF 65535",
        *(f"#define G{g.upper()} {n}" for g, n in GROUPS.items()),
    ]


GLOBALS = """
short s = S_NOM;
byte G;
bit stuck, rec_stuck;
unsigned rc : 16 = OFF;
byte dl, fz, fl, fe, fc;
bit he, hf;
short hc, cr;
short rb;
short dc;
short a, ps, e, b, j, q, maxlow;
byte k, n;
int ix, ws;
bit nominal, anom, calm, heal;
"""


def _body(prop: str) -> str:
    """What the claim of ``prop`` watches."""
    if prop == "bounded_recovery":
        return "(rc == OFF || rc < rb) && !rec_stuck"
    return f"ok_{prop}"


def _group(prop: str) -> str:
    return "G" + PROPERTY_GROUP.get(prop, "main").upper()


def claim(prop: str) -> str:
    """The never claim of ``prop`` (the negation of "its bit always holds"), in the run group
    it is checked in; other groups block the claim at once, so SPIN does not search them."""
    body = _body(prop)
    return (
        f"never {prop} {{ /* [] ({body}) */\n"
        f"start: if :: G == 0 -> goto start :: G == {_group(prop)} -> goto watch fi;\n"
        f"watch: do :: !({body}) -> break :: else -> skip od\n}}"
    )


def claim_every(props: Sequence[str]) -> str:
    """The never claim ``every``: all the claims of ``props`` at once, each in its own group,
    over every group and walk (one search, when they all hold, instead of one per claim)."""
    body = " &&\n  ".join(f"(G != {_group(p)} || {_body(p)})" for p in props)
    return (
        f"never every {{ /* [] of every claim, in its group */\n"
        "start: if :: G == 0 -> goto start :: G != 0 -> goto watch fi;\n"
        f"watch: do\n:: !(\n  {body}) -> break\n:: else -> skip\nod\n}}"
    )
