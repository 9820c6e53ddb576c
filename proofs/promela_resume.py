"""The Promela pieces of the resume properties (issue 22), added to the model only when the
spec has a ``resume:`` rule (the model of every other spec is unchanged).

Tables (see :mod:`~deepguard.proofs.promela_text` for the others):

=========  ======================================================================
table      one entry per … : value
=========  ======================================================================
T_rev      symbol: a step of resume evidence (the facts' ``evidence``)
T_rad      symbol: some advisory signal above N or faulted
T_rdt      symbol: some decisive signal at its top band
T_rdp      symbol x level: the level protects what the decisive signals at their top band decide
T_rcp      edit x context: covers the resume cap there
=========  ======================================================================

State variables, updated in the main run group: ``rv`` the consecutive steps of evidence taken
in MANUAL (at most ``RESUME_AFTER``), ``rz`` in a capped episode (since a resume, every step
with an advisory signal off N), ``rr`` in a resumed run (since a resume, until NOMINAL).

>>> "ok_resume_evidence" in RESUME_STEP and ESCALATION_EXEMPT.startswith(ESCALATION)
True
"""

from __future__ import annotations

from deepguard.enforcer import Automaton, Edit

from .facts import GuardFacts

#: the properties SPIN decides when the spec has a resume rule
RESUME_PROPERTIES: tuple[str, ...] = ("resume_evidence", "resume_capped", "resume_restops")
#: the escalation-order line of the step, and the same with the MANUAL exemption
ESCALATION = "    ok_escalation_order = (T_lvl[s] >= maxlow)"
ESCALATION_EXEMPT = ESCALATION + " || (T_mdl[ps] == MANUAL && T_mdl[s] == MANUAL)"
#: where the resume block goes in the step
BEFORE = "    /* bounded healing:"
RESUME_GLOBALS = "short rv;\nbit rz, rr;\n"
RESUME_STEP = """    /* resume (issue 22): a step from a hand-over state into an automatic one */
    if
    :: G == GMAIN && T_mdl[ps] != AUTO && T_mdl[s] == AUTO ->
       ok_resume_evidence = T_hum[a] == HREENG && T_rev[a] && T_mdl[ps] == MANUAL &&
           rv + 1 >= RESUME_AFTER;
       ok_resume_capped = T_rcp[e * NCTX + T_ctx[a]];
       rz = 1; rr = 1
    :: G == GMAIN && !(T_mdl[ps] != AUTO && T_mdl[s] == AUTO) ->
       ok_resume_capped = !(rz && T_hum[a] != HTAKE && T_rad[a] && !T_rcp[e * NCTX + T_ctx[a]]);
       ok_resume_restops = !(rr && ps != S_NOM && T_mdl[ps] == AUTO && T_hum[a] != HTAKE &&
           T_rdt[a] && !(T_bok[e] && T_rdp[a * NLVL1 + T_lvl[s]]));
       rz = rz && T_hum[a] != HTAKE && T_rad[a] && T_mdl[s] != MANUAL;
       rr = rr && T_hum[a] != HTAKE && ps != S_NOM && T_mdl[s] != MANUAL
    :: else
    fi;
    if
    :: G == GMAIN && T_mdl[ps] == MANUAL && T_rev[a] && T_mdl[s] == MANUAL ->
       if :: rv < RESUME_AFTER -> rv++ :: else fi
    :: else -> rv = 0
    fi;
"""


def manual_raises_level(automaton: Automaton) -> bool:
    """Some MANUAL-mode state has a transition into a state of a level above 0 outside
    MANUAL: only then can the escalation order's MANUAL exemption matter (every MANUAL-mode
    state has level 0), so only then is it written into the model."""
    info = {s.name: s for s in automaton.states}
    return any(
        info[src].mode == "manual" and info[dst].mode != "manual" and info[dst].level > 0
        for src, _, dst, _, _ in automaton.edges
        if src in info and dst in info
    )


def resume_tables(
    facts: GuardFacts, edits: list[Edit], contexts: list[int]
) -> dict[str, tuple[str, list[int]]]:
    """The tables of the resume properties (``facts.resume`` must be set)."""
    rf = facts.resume
    assert rf is not None
    return {
        "T_rev": ("byte", [int(x) for x in rf.evidence]),
        "T_rad": ("byte", [int(x) for x in rf.advisory_off]),
        "T_rdt": ("byte", [int(bool(x)) for x in rf.decisive_top]),
        "T_rdp": (
            "byte",
            [
                int(bool(x) and x <= facts.protects[n])
                for x in rf.decisive_top
                for n in range(facts.top + 1)
            ],
        ),
        "T_rcp": ("byte", [int(ed.covers(rf.cap[ctx])) for ed in edits for ctx in contexts]),
    }
