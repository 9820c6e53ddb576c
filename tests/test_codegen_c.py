"""The generated C enforcer: strict C99, and bit-identical to the Python runtime.

The differential tests drive the Python :class:`~deepguard.enforcer.Enforcer` and the C code
(through :mod:`deepguard.enforcer.cbackend`, compiled with the system ``cc``) with the same
random steps — per signal a band index (out-of-range ones included), a raw score (cut points
and non-finite ones included) or nothing; speeds on and around every speed cut (unusable ones
included); human events (unknown ones included) and commands (non-finite ones included) — and
require the same state, edit, fault flag and the same bits of O′ at every step: in a C batch
(:meth:`CEnforcer.run`), and step by step through :meth:`CEnforcer.step` with every kind of
verdict the Python runtime accepts (:class:`~deepguard.specs.Verdict`, faulted or out of range,
band names, numpy scalars, ``None``, unknown signals). The paper spec (v1) and every v2 example
go through the same generator and the same C.
"""

from __future__ import annotations

import math
import random
import struct
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings

from deepguard.enforcer import Automaton, Enforcer, compile_spec
from deepguard.enforcer.cbackend import SCORE, STRICT_FLAGS, CEnforcer, c_compiler
from deepguard.enforcer.codegen_c import write_c
from deepguard.proofs.strategies import guard_specs, v2_spec_documents
from deepguard.specs import SpecV2, Verdict, load_spec, shipped_spec_path

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")

_HUMANS = ("none", "takeover", "reengage")


class _NoAudit:
    def append(self, decision: object, escalated: bool = False) -> None:
        """Drop the record (the differential test compares decisions, not logs)."""


def test_generated_c_compiles_with_strict_warnings(tmp_path: Path) -> None:
    automaton = compile_spec(load_spec(shipped_spec_path()))
    header, source = write_c(automaton, tmp_path)
    text = header.read_text()
    assert automaton.sha256() in text and automaton.spec.sha256() in text
    for forbidden in ("malloc", "free(", "calloc"):
        assert forbidden not in source.read_text()
    done = subprocess.run(
        [c_compiler(), *STRICT_FLAGS, "-c", str(source), "-o", str(tmp_path / "g.o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr


EXAMPLES = sorted(
    p
    for p in (Path(__file__).resolve().parents[1] / "examples" / "specs").glob("*.yaml")
    if p.name != "malformed.yaml"
)
SPECS = [shipped_spec_path(n) for n in ("deepguard", "deepguard-calibrated", "deepguard-aware")]


def _bands(automaton: Automaton) -> dict:
    """Every signal's cut points; a false-alarm-rate signal gets a made-up monotone calibration."""
    return {
        name: signal.resolve(lambda far: -math.log(far))
        for name, signal in automaton.spec.signals.items()
    }


def _inputs(automaton: Automaton, n: int, seed: int) -> dict[str, list]:
    """``n`` random steps (see the module docstring), as lists for the C batch and Python."""
    rng = random.Random(seed)
    cuts = [tuple(b.cuts) for b in _bands(automaton).values()]
    speed_cuts = list(automaton.speed_cuts)
    specials = [0.0, -0.0, 1.0, 1e300, -1e300, math.nan, math.inf, -math.inf]
    edits = automaton.table.edits
    caps = sorted({e.max_throttle for e in edits} | {e.min_brake for e in edits})
    bands, scores, speeds, humans, commands, verdicts = [], [], [], [], [], []
    for _ in range(n):
        verdict = {}
        for name, zones, cs in zip(automaton.signals, automaton.signal_zones, cuts):
            r = rng.random()
            if r < 0.3:
                z = rng.randrange(len(zones)) if rng.random() > 0.05 else rng.choice((-1, 9))
                bands.append(z), scores.append(0.0)
                verdict[name] = z
            elif r < 0.98:
                lo, hi = min(cs), max(cs)
                score = (
                    rng.choice(cs)
                    if rng.random() < 0.1
                    else rng.choice((math.nan, math.inf, -math.inf))
                    if rng.random() < 0.01
                    else rng.uniform(lo - (hi - lo) * 0.3, hi + (hi - lo) * 0.3)
                )
                bands.append(SCORE), scores.append(score)
                verdict[name] = score
            else:  # missing: a fault of that signal
                bands.append(-1), scores.append(0.0)
        verdicts.append(verdict)
        q = rng.random()
        speeds.append(
            rng.uniform(0.0, 1.5 * speed_cuts[-1])
            if q < 0.85
            else rng.choice(speed_cuts)
            if q < 0.95
            else rng.choice((-1.0, math.nan, math.inf, -0.0, 0.0))
        )
        h = rng.random()
        humans.append(0 if h < 0.9 else 1 if h < 0.94 else 2 if h < 0.98 else 7)
        for _axis in range(3):
            c = rng.random()
            commands.append(
                rng.uniform(-0.5, 1.5)
                if c < 0.85
                else rng.choice(caps)
                if c < 0.97
                else rng.choice(specials)
            )
    return {
        "bands": bands,
        "scores": scores,
        "speeds": speeds,
        "humans": humans,
        "commands": commands,
        "verdicts": verdicts,
    }


def assert_same_decisions(automaton: Automaton, n: int, seed: int) -> int:
    """Drive the Python runtime and the C batch with the same ``n`` steps; fail on the first
    difference of state, edit, fault flag or the bits of O′. Returns the faulted steps."""
    data = _inputs(automaton, n, seed)
    bands = _bands(automaton)
    c_states, c_edits, c_faults, c_out = CEnforcer(automaton, bands).run(
        data["bands"], data["scores"], data["speeds"], data["humans"], data["commands"]
    )
    python = Enforcer(automaton, bands=bands, audit=_NoAudit())
    index = {s.name: i for i, s in enumerate(automaton.states)}
    edit_index = {e: i for i, e in enumerate(automaton.table.edits)}
    cmd = data["commands"]
    pack = struct.Struct("<3d").pack
    for i in range(n):
        h = data["humans"][i]
        d = python.step(
            data["verdicts"][i],
            (cmd[3 * i], cmd[3 * i + 1], cmd[3 * i + 2]),
            data["speeds"][i],
            _HUMANS[h] if h < 3 else "bogus",
        )
        got = (c_states[i], c_edits[i], bool(c_faults[i]), pack(*c_out[3 * i : 3 * i + 3]))
        want = (index[d.state], edit_index[d.edit], d.fault, pack(*d.command))
        assert got == want, (
            f"step {i}: C {got} != Python {want}; verdicts={data['verdicts'][i]!r} "
            f"speed={data['speeds'][i]!r} human={h} command={cmd[3 * i : 3 * i + 3]}"
        )
    return sum(c_faults)


@pytest.mark.parametrize("path", SPECS + EXAMPLES, ids=lambda p: p.stem)
def test_c_compiles_strictly_and_embeds_both_hashes(path: Path, tmp_path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    header, source = write_c(automaton, tmp_path)
    text = header.read_text()
    assert automaton.sha256() in text and automaton.spec.sha256() in text
    assert "malloc" not in source.read_text()
    done = subprocess.run(
        [c_compiler(), *STRICT_FLAGS, "-c", str(source), "-o", str(tmp_path / "g.o")],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 0, done.stderr


@pytest.mark.parametrize("steps", [200_000, pytest.param(1_000_000, marks=pytest.mark.slow)])
def test_c_equals_python_on_long_runs_of_the_paper_spec(steps: int) -> None:
    automaton = compile_spec(load_spec(shipped_spec_path()))
    faulted = assert_same_decisions(automaton, steps, seed=14)
    assert 0 < faulted < steps


@pytest.mark.parametrize("path", SPECS + EXAMPLES, ids=lambda p: p.stem)
def test_c_equals_python_on_5e4_steps(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    faulted = assert_same_decisions(automaton, 50_000, seed=14)
    assert 0 < faulted < 50_000  # the fault paths were exercised, and not only them


def _any_verdict(rng: random.Random, zones: tuple[str, ...], cuts: tuple[float, ...]) -> object:
    """A verdict of any kind the Python runtime reads (valid or a fault)."""
    r = rng.random()
    if r < 0.3:
        return rng.uniform(0.0, 1.3 * cuts[-1])
    if r < 0.45:
        return rng.choice(zones) if rng.random() < 0.9 else "B9"
    if r < 0.55:
        return rng.randrange(-1, len(zones) + 2)
    if r < 0.7:
        fault = rng.random() < 0.3
        return Verdict(zone=rng.randrange(0, len(zones) + 1), score=0.0, error=0.0, fault=fault)
    if r < 0.8:
        return rng.choice((np.float32(cuts[0]), np.float64(cuts[-1]), np.int64(1)))
    if r < 0.85:
        return rng.choice((math.nan, None, True, 1.5 * 1j))
    return cuts[rng.randrange(len(cuts))]


@pytest.mark.parametrize("path", SPECS + EXAMPLES, ids=lambda p: p.stem)
def test_c_step_reads_every_verdict_as_python_does(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    bands = _bands(automaton)
    python, c = Enforcer(automaton, bands=bands, audit=_NoAudit()), CEnforcer(automaton, bands)
    rng = random.Random(19)
    names = automaton.signals
    for i in range(5_000):
        verdicts: object = {
            n: _any_verdict(rng, z, tuple(bands[n].cuts))
            for n, z in zip(names, automaton.signal_zones)
        }
        if rng.random() < 0.05:
            verdicts["bogus"] = 1  # an unknown signal: a whole-step fault
        if rng.random() < 0.05:
            del verdicts[names[0]]  # a missing signal: a fault of that signal
        if len(names) == 1 and verdicts and rng.random() < 0.5:
            verdicts = next(iter(verdicts.values()))  # the verdict alone
        speed = rng.choice((0.0, 0.3, 0.5, 3.0, 12.0, 20.0, 40.0, -1.0, math.nan))
        human = rng.choice(("none",) * 8 + ("takeover", "reengage", "bogus"))
        command = (rng.uniform(-1, 1), rng.uniform(0, 1), rng.uniform(0, 1))
        want = python.step(verdicts, command, speed, human)
        got = c.step(verdicts, command, speed, human)
        assert got._replace(reason="") == want._replace(reason=""), (i, verdicts, got, want)


def test_c_step_matches_the_python_decision_api() -> None:
    automaton = compile_spec(load_spec(EXAMPLES[-1]))
    c, python = CEnforcer(automaton), Enforcer(automaton)
    for verdicts, speed, human in [
        ({"novelty": 0.01, "uncertainty": 0.1}, 8.0, "none"),
        ({"novelty": 0.06, "uncertainty": 0.4}, 8.0, "none"),
        ({"novelty": "B3", "uncertainty": 0}, 0.0, "none"),
        ({"novelty": 0.01}, 8.0, "none"),
        ({"novelty": 0.01, "speed": 1.0}, 3.0, "takeover"),
        ({"novelty": 0.01, "uncertainty": 0.1}, 3.0, "reengage"),
    ]:
        want = python.step(verdicts, (0.1, 0.7, 0.0), speed, human)
        got = c.step(verdicts, (0.1, 0.7, 0.0), speed, human)
        assert got._replace(reason="") == want._replace(reason=""), (got, want)
        assert want.reason.startswith(got.reason)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(v2_spec_documents())
def test_c_equals_python_on_generated_v2_specs(document: dict) -> None:
    automaton = compile_spec(SpecV2.model_validate(document))
    assert_same_decisions(automaton, 5_000, seed=len(document["levels"]))


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(guard_specs())
def test_c_equals_python_on_generated_v1_specs(spec) -> None:
    assert_same_decisions(compile_spec(spec), 10_000, seed=len(spec.name))
