"""The SPIN engine: a second, independent verdict on the property catalogue (issue 14).

:func:`check_with_spin` exports the automaton with
:func:`~deepguard.proofs.promela.promela_model`, builds SPIN's verifier once (``spin -a``, then
``cc`` on ``pan.c``) and runs it once per never claim (``pan -N <property>``); a violation's
trail is replayed (``pan -r``: the model embeds C) and read back into the same input-symbol
trace as the built-in checker's (:mod:`~deepguard.proofs.machine` steps). Reachability and
deadlock freedom come from SPIN's *unreached code* report on the forward and backward walks;
determinism/totality and the nesting of the declared actions are structural and decided here on
the transition list and the spec (stated in each result's message).

SPIN is Debian's ``spin`` package; :func:`spin_available` says whether it (and a C compiler)
can be found. The result is a :class:`~deepguard.proofs.checker.CheckReport`, as from
:func:`~deepguard.proofs.checker.check`.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> if spin_available():
...     report = check_with_spin(compile_spec(load_spec(shipped_spec_path())))
...     assert report.holds and len(report.results) == 20
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
from collections import Counter
from collections.abc import Iterable
from pathlib import Path

from deepguard.enforcer import Automaton

from .catalogue import CATALOGUE, PROPERTY_IDS, Property
from .checker import CheckReport
from .errors import ProofError
from .facts import guard_facts
from .machine import PropertyResult, TraceStep
from .promela import LTL_PROPERTIES, PromelaModel, promela_model

#: pan's search depth bound and hash table size (2**HASH_BITS slots; collisions are resolved)
MAX_DEPTH = 1_000_000
HASH_BITS = 18
_STEP = re.compile(r"DGSTEP (\d+) (\d+) (\d+) (\d+) (\d+)")
_UNREACHED = re.compile(r"model\.pml:(\d+), state")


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


def _ltl_result(
    model: PromelaModel, automaton: Automaton, workdir: Path, prop: Property
) -> PropertyResult:
    out = _pan(workdir, prop.id)
    stored = int(re.search(r"(\d+) states, stored", out).group(1))  # type: ignore[union-attr]
    trail = workdir / "model.pml.trail"
    if int(re.search(r"errors: (\d+)", out).group(1)) == 0:  # type: ignore[union-attr]
        return PropertyResult(prop, True, stored)
    trail.unlink()
    _pan(workdir, prop.id, shortest=True)  # iterative search for the shortest counterexample
    trace = _trace(model, automaton, workdir, prop.id)
    trail.unlink(missing_ok=True)
    return PropertyResult(prop, False, stored, f"SPIN: never claim {prop.id} matched", trace)


def _reach_results(
    model: PromelaModel, automaton: Automaton, workdir: Path, props: dict[str, Property]
) -> tuple[list[PropertyResult], int]:
    out = _pan(workdir, "reach")
    section = out.split("unreached in proctype env", 1)[-1].split("unreached in claim", 1)[0]
    missed = {int(n) for n in _UNREACHED.findall(section)}
    forward = {name for line, name in model.forward_lines.items() if line not in missed}
    backward = {name for line, name in model.backward_lines.items() if line not in missed}
    infos = {st.name: st for st in automaton.states}
    results = []
    reached_levels = {infos[n].level for n in forward if infos[n].mode == "auto"}
    names = guard_facts(automaton).level_names
    missing = [names[n - 1] for n in range(1, len(names) + 1) if n not in reached_levels]
    dead = [n for n in model.states if n not in forward]
    why = (
        f"level(s) {', '.join(missing)} unreachable"
        if missing
        else f"state(s) {', '.join(dead[:10])} unreachable from NOMINAL"
        if dead
        else ""
    )
    results.append(PropertyResult(props["reachability"], not why, len(model.states), why))
    stuck = [n for n in model.states if n in forward and n not in backward]
    results.append(
        PropertyResult(
            props["no_deadlock"],
            not stuck,
            len(forward),
            f"NOMINAL cannot be reached from {stuck[0]}" if stuck else "",
        )
    )
    return results, len(forward)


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
        "; ".join(missing) or "structural (decided on the spec, not by SPIN)",
    )
    return [det, nested]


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
        reach, reachable = _reach_results(model, automaton, folder, props)
        results.update({r.id: r for r in reach})
        for pid in LTL_PROPERTIES:
            if pid in wanted:
                results[pid] = _ltl_result(model, automaton, folder, props[pid])
    return CheckReport(
        spec_name=automaton.spec.name,
        spec_sha256=automaton.spec.sha256(),
        automaton_sha256=automaton.sha256(),
        states=len(model.states),
        symbols=len(automaton.alphabet),
        reachable=reachable,
        results=tuple(results[p.id] for p in CATALOGUE if p.id in wanted),
    )
