"""The SPIN engine: a second, independent verdict on the property catalogue (issue 14).

:func:`check_with_spin` exports the automaton with
:func:`~deepguard.proofs.promela.promela_model`, builds SPIN's verifier once (``spin -a``, then
``cc`` on ``pan.c``) and runs it on the never claim ``every`` (all claims, each in its run
group, in one search); when that finds a violation, it runs once per never claim (``pan -N
<property>``) to tell which properties fail, and a violation's trail is replayed (``pan -r``:
the model embeds C) and read back into the same input-symbol trace as the built-in checker's
(:mod:`~deepguard.proofs.machine` steps). Reachability and deadlock freedom come from the
states SPIN's search enters on the reachability walks (forwards over the fault-free
transitions, backwards and forwards over all of them: printed by embedded C the first time);
determinism/totality, the nesting of the declared actions, the four properties of the spec
itself (levels_restrict, absolute_floors, dwell_floor, measured_cuts) and decisive_signals' rule
that every requirement is decided by some decisive signal are structural and decided here on the
transition list and the spec (stated in each result's message).

SPIN is Debian's ``spin`` package; :func:`spin_available` says whether it (and a C compiler)
can be found. The result is a :class:`~deepguard.proofs.checker.CheckReport`, as from
:func:`~deepguard.proofs.checker.check`.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> if spin_available():
...     report = check_with_spin(compile_spec(load_spec(shipped_spec_path())))
...     assert report.holds and len(report.results) == 30
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from collections import Counter
from collections.abc import Iterable
from dataclasses import replace
from pathlib import Path

from deepguard.enforcer import Automaton

from .catalogue import CATALOGUE, PROPERTY_IDS, Property
from .checker import CheckReport
from .errors import ProofError
from .facts import guard_facts
from .machine import Machine, PropertyResult, TraceStep
from .promela import PromelaModel, promela_model
from .promela_resume import RESUME_PROPERTIES
from .promela_text import WALKS
from .properties_spec import DECISIONS as SPEC_DECISIONS

#: pan's search depth bound and hash table size (2**HASH_BITS slots; collisions are resolved)
MAX_DEPTH = 1_000_000
HASH_BITS = 18
_STEP = re.compile(r"DGSTEP (\d+) (\d+) (\d+) (\d+) (\d+)")
_WALKED = re.compile(r"^DGW (\d+)$", re.MULTILINE)
_ON_THE_SPEC = "structural (decided on the spec, not by SPIN)"


def spin_available() -> bool:
    """True when ``spin`` and a C compiler (``cc`` or ``gcc``) are on the PATH.

    >>> isinstance(spin_available(), bool)
    True
    """
    return shutil.which("spin") is not None and _compiler() is not None


def _compiler() -> str | None:
    return shutil.which("cc") or shutil.which("gcc")


def _run(args: list[str], cwd: Path, timeout: float = 600) -> str:
    done = subprocess.run(
        args, cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )
    if done.returncode != 0 and not args[0].startswith("./pan"):
        raise ProofError(f"{' '.join(args[:2])} failed: {(done.stdout + done.stderr)[-2000:]}")
    return done.stdout + done.stderr


def build_verifier(model: PromelaModel, workdir: Path) -> Path:
    """Write ``model.pml`` into ``workdir`` and build SPIN's verifier ``pan`` there."""
    if not spin_available():
        raise ProofError("SPIN is not installed (Debian: apt-get install spin) or no C compiler")
    (workdir / "model.pml").write_text(model.text)
    _run(["spin", "-a", "model.pml"], workdir)
    cc = _compiler()
    assert cc is not None
    _run([cc, "-O0", "-w", "-DNOREDUCE", "-DSAFETY", "-o", "pan", "pan.c"], workdir)
    return workdir / "pan"


def _shortest_verifier(workdir: Path) -> str:
    """``pan_reach``: the verifier built with ``-DREACH``, which ``pan -i`` needs to find the
    *shortest* trail; built only once a claim is violated (it searches up to 20x slower)."""
    if not (workdir / "pan_reach").exists():
        cc = _compiler()
        assert cc is not None
        flags = ["-O0", "-w", "-DNOREDUCE", "-DSAFETY", "-DREACH"]
        _run([cc, *flags, "-o", "pan_reach", "pan.c"], workdir)
    return "./pan_reach"


def _pan(workdir: Path, claim: str, shortest: bool = False) -> str:
    binary = _shortest_verifier(workdir) if shortest else "./pan"
    args = [binary, "-N", claim, "-E", f"-m{MAX_DEPTH}", f"-w{HASH_BITS}"]
    out = _run(args + (["-i"] if shortest else []), workdir)
    if "max search depth too small" in out:
        raise ProofError(f"pan's depth bound {MAX_DEPTH} is too small for claim {claim}")
    if "errors:" not in out:
        raise ProofError(f"pan gave no verdict for claim {claim}: {out[-2000:]}")
    return out


def _trace(model: PromelaModel, automaton: Automaton, workdir: Path, claim: str) -> tuple:
    """Replay the trail of ``claim`` and read it back as input-symbol steps."""
    out = _run(["./pan", "-r", "-S", "-N", claim], workdir)  # the model embeds C: not spin -t
    steps: list[TraceStep] = []
    for line in out.splitlines():
        if "DGRESTART" in line:  # restrictiveness: the compared run starts again at NOMINAL
            steps = []
            continue
        match = _STEP.search(line)
        if not match:
            continue
        src, sym, dst, edit, stuck = map(int, match.groups())
        steps.append(
            TraceStep(
                model.states[src],
                automaton.describe_symbol(sym),
                "(no transition)" if stuck else model.states[dst],
                model.edits[edit].describe(),
            )
        )
    return tuple(steps)


def _verdict(out: str) -> tuple[bool, int]:
    """(no error found, states stored) of a pan run."""
    stored = int(re.search(r"(\d+) states, stored", out).group(1))  # type: ignore[union-attr]
    return int(re.search(r"errors: (\d+)", out).group(1)) == 0, stored  # type: ignore[union-attr]


def _ltl_result(
    model: PromelaModel, automaton: Automaton, workdir: Path, prop: Property
) -> PropertyResult:
    holds, stored = _verdict(_pan(workdir, prop.id))
    trail = workdir / "model.pml.trail"
    if holds:
        return PropertyResult(prop, True, stored)
    trail.unlink()
    _pan(workdir, prop.id, shortest=True)  # iterative search for the shortest counterexample
    trace = _trace(model, automaton, workdir, prop.id)
    trail.unlink(missing_ok=True)
    return PropertyResult(prop, False, stored, f"SPIN: never claim {prop.id} matched", trace)


def _reach_results(
    model: PromelaModel, automaton: Automaton, out: str, props: dict[str, Property]
) -> tuple[list[PropertyResult], int]:
    """Reachability (forwards over the fault-free transitions) and deadlock freedom (the states
    reached over all transitions that the backward walk does not reach) from the states the
    walks printed in pan's output ``out``."""
    size = len(model.states)
    walked = {tag: {automaton.initial} for tag in WALKS}
    for x in map(int, _WALKED.findall(out)):
        walked[list(WALKS)[x // size]].add(model.states[x % size])
    forward, reached, backward = walked["f"], walked["g"], walked["b"]
    infos = {st.name: st for st in automaton.states}
    reached_levels = {infos[n].level for n in forward if infos[n].mode == "auto"}
    names = guard_facts(automaton).level_names
    missing = [names[n - 1] for n in range(1, len(names) + 1) if n not in reached_levels]
    dead = [n for n in model.states if n not in forward]
    more = f" and {len(dead) - 10} more" if len(dead) > 10 else ""
    how = " (reached only through a monitor fault)" if set(dead) <= reached else ""
    why = (
        f"level(s) {', '.join(missing)} unreachable from NOMINAL without a monitor fault"
        if missing
        else f"state(s) {', '.join(dead[:10])}{more} unreachable from NOMINAL on fault-free "
        f"inputs{how}"
        if dead
        else ""
    )
    stuck = [n for n in model.states if n in reached and n not in backward]
    results = [
        PropertyResult(props["reachability"], not why, len(model.states), why),
        PropertyResult(
            props["no_deadlock"],
            not stuck,
            len(reached),
            f"NOMINAL cannot be reached from {stuck[0]}" if stuck else "",
        ),
    ]
    return results, len(reached)


def _structural(automaton: Automaton, props: dict[str, Property]) -> list[PropertyResult]:
    """Determinism/totality on the transition list and the nesting of actions on the spec."""
    names = {st.name for st in automaton.states}
    n_sym = len(automaton.alphabet)
    counts = Counter((src, sym) for src, sym, dst, _, _ in automaton.edges)
    bad = [
        (src, sym)
        for src, sym, dst, _, _ in automaton.edges
        if src not in names or dst not in names or not 0 <= sym < n_sym
    ]
    lacking = next(((n, x) for n in names for x in range(n_sym) if counts[(n, x)] != 1), None)
    why = (
        f"transition {bad[0]} has no valid state or symbol"
        if bad
        else f"{lacking[0]} has {counts[lacking]} transitions on "
        f"{automaton.describe_symbol(lacking[1])}"
        if lacking
        else ""
    )
    det = PropertyResult(
        props["determinism_totality"],
        not why,
        len(names) * n_sym,
        why or "structural (decided on the transition list, not by SPIN)",
    )
    facts = guard_facts(automaton)
    names, actions = facts.level_names, facts.level_actions
    missing = [
        f"{names[k + 1]} lacks {names[k]}'s {action}"
        for k in range(len(names) - 1)
        for action in actions[k]
        if action not in actions[k + 1]
    ]
    nested = PropertyResult(
        props["nested_actions"],
        not missing,
        max(len(names) - 1, 0),
        "; ".join(missing) or _ON_THE_SPEC,
    )
    return [det, nested, *_on_the_spec(automaton, props)]


def _on_the_spec(automaton: Automaton, props: dict[str, Property]) -> list[PropertyResult]:
    """The properties of the spec itself (levels_restrict, absolute_floors, dwell_floor,
    measured_cuts): the machine plays no part in them, so they are the checker's own decisions
    on the spec (:mod:`~deepguard.proofs.properties_spec`), not SPIN's."""
    machine = Machine(automaton)
    results = []
    for pid, decide in SPEC_DECISIONS.items():
        result = decide(machine, props[pid])
        results.append(result if not result.holds else replace(result, message=_ON_THE_SPEC))
    return results


def _every_requirement_decided(automaton: Automaton, result: PropertyResult) -> PropertyResult:
    """``decisive_signals``' part on the spec: every requirement is decided by some decisive
    signal (otherwise SPIN's verdict on the steps does not matter)."""
    requirements = automaton.spec.requirements
    decided = {req for reqs in guard_facts(automaton).decides.values() for req in reqs}
    undecided = [req for req in requirements if req not in decided]
    if not undecided:
        return result
    why = (
        f"no decisive signal decides {', '.join(undecided)}: no evidence alone ever stops the "
        "car for it (decided on the spec, not by SPIN)"
    )
    return PropertyResult(result.property, False, len(requirements), why)


def _resume_on_the_spec(
    automaton: Automaton, props: dict[str, Property], results: dict[str, PropertyResult]
) -> dict[str, PropertyResult]:
    """The resume properties where SPIN has no claim for them: without a ``resume:`` rule they
    hold vacuously; ``resume_evidence``'s part on the spec (``after`` at least 0.5 s of steps)
    is decided on the spec, not by SPIN."""
    rule = guard_facts(automaton).resume
    if rule is None:
        why = "no resume rule: holds vacuously (decided on the spec, not by SPIN)"
        return {pid: PropertyResult(props[pid], True, 0, why) for pid in RESUME_PROPERTIES}
    if rule.after >= rule.least_after or "resume_evidence" not in results:
        return {}
    why = (
        f"resume.after is {rule.after} step(s), less than the 0.5 s of evidence a resume needs "
        f"({rule.least_after} steps; decided on the spec, not by SPIN)"
    )
    return {"resume_evidence": PropertyResult(props["resume_evidence"], False, 1, why)}


def check_with_spin(
    automaton: Automaton,
    properties: Iterable[str] | None = None,
    workdir: str | os.PathLike[str] | None = None,
) -> CheckReport:
    """Check the catalogue (or the named ``properties``) on ``automaton`` with SPIN.

    ``workdir`` keeps the model, ``pan`` and the trails (a temporary folder otherwise). Raises
    :class:`~deepguard.proofs.ProofError` for an unknown property or when SPIN is missing.
    """
    wanted = tuple(properties) if properties is not None else PROPERTY_IDS
    unknown = [p for p in wanted if p not in PROPERTY_IDS]
    if unknown:
        raise ProofError(f"unknown properties {unknown}; known: {', '.join(PROPERTY_IDS)}")
    props = {p.id: p for p in CATALOGUE}
    model = promela_model(automaton)
    with tempfile.TemporaryDirectory(prefix="deepguard-spin-") as tmp:
        folder = Path(workdir) if workdir is not None else Path(tmp)
        folder.mkdir(parents=True, exist_ok=True)
        build_verifier(model, folder)
        results = {r.id: r for r in _structural(automaton, props)}
        holds, stored = _verdict(out := _pan(folder, "every"))  # all claims in one search
        if not holds:
            (folder / "model.pml.trail").unlink(missing_ok=True)
            out = _pan(folder, "reach")
        reach, reachable = _reach_results(model, automaton, out, props)
        results.update({r.id: r for r in reach})
        for pid in model.claims[1:-1]:  # the never claims, "reach" and "every" aside
            if pid in wanted:
                results[pid] = (
                    PropertyResult(props[pid], True, stored)
                    if holds
                    else _ltl_result(model, automaton, folder, props[pid])
                )
    results.update(_resume_on_the_spec(automaton, props, results))
    if "decisive_signals" in results:
        results["decisive_signals"] = _every_requirement_decided(
            automaton, results["decisive_signals"]
        )
    return CheckReport(
        spec_name=automaton.spec.name,
        spec_sha256=automaton.spec.sha256(),
        automaton_sha256=automaton.sha256(),
        states=len(model.states),
        symbols=len(automaton.alphabet),
        reachable=reachable,
        results=tuple(results[p.id] for p in CATALOGUE if p.id in wanted),
    )
