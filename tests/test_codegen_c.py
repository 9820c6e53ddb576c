"""The generated C enforcer: strict C99, and bit-identical to the Python runtime (issue 14).

The differential test drives the Python :class:`~deepguard.enforcer.Enforcer` and the C code
(through :mod:`deepguard.enforcer.cbackend`, compiled with the system ``cc``) with the same
random steps — scores and zones (out-of-range ones included), speeds (unusable ones included),
human events (unknown ones included) and commands (non-finite ones included) — and requires
the same state, edit, fault flag and the same bits of O′ at every step.
"""

from __future__ import annotations

import math
import random
import struct
import subprocess
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings

from deepguard.enforcer import Automaton, Enforcer, compile_spec
from deepguard.enforcer.cbackend import SCORE, STRICT_FLAGS, CEnforcer, c_compiler
from deepguard.enforcer.codegen_c import write_c
from deepguard.proofs.strategies import guard_specs, v2_spec_documents
from deepguard.specs import ResolvedBands, SpecV2, load_spec, shipped_spec_path

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")

_HUMANS = ("none", "takeover", "reengage")


class _NoAudit:
    def append(self, decision: object, escalated: bool = False) -> None:
        """Drop the record (the differential test compares decisions, not logs)."""


def _inputs(automaton: Automaton, n: int, seed: int) -> dict[str, list]:
    """``n`` random steps, as lists for the C batch and the Python runtime."""
    rng = random.Random(seed)
    cuts = list(_bands(automaton).cuts)
    stop = automaton.spec.timing.stop_speed
    n_zones = len(automaton.zones)
    specials = [0.0, -0.0, 1.0, 1e300, -1e300, math.nan, math.inf, -math.inf]
    caps = sorted(
        {e.max_throttle for e in automaton.table.edits}
        | {e.min_brake for e in automaton.table.edits}
    )
    zones, scores, faults, speeds, humans, commands, verdicts = [], [], [], [], [], [], []
    for _ in range(n):
        r = rng.random()
        if r < 0.35:
            z = rng.randrange(n_zones) if rng.random() > 0.03 else rng.choice((-1, n_zones))
            zones.append(z), scores.append(0.0), verdicts.append(z)
        else:
            lo, hi = min(cuts), max(cuts)
            score = (
                rng.choice(cuts)
                if rng.random() < 0.1
                else rng.choice((math.nan, math.inf))
                if rng.random() < 0.01
                else rng.uniform(lo - (hi - lo) * 0.2, hi + (hi - lo) * 0.2)
            )
            zones.append(SCORE), scores.append(score), verdicts.append(score)
        faults.append(0)
        q = rng.random()
        speed = (
            rng.uniform(0.0, 2 * stop)
            if q < 0.9
            else stop
            if q < 0.95
            else rng.choice((-1.0, math.nan, math.inf, -0.0, 0.0))
        )
        speeds.append(speed)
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
        "zones": zones,
        "scores": scores,
        "faults": faults,
        "speeds": speeds,
        "humans": humans,
        "commands": commands,
        "verdicts": verdicts,
    }


def _bands(automaton: Automaton) -> ResolvedBands:
    """The spec's thresholds; a false-alarm-rate spec gets a made-up monotone calibration."""
    return automaton.spec.bands.resolve(lambda far: -math.log(far))


def assert_same_decisions(automaton: Automaton, n: int, seed: int) -> None:
    """Drive Python and C with the same ``n`` steps; fail on the first difference."""
    data = _inputs(automaton, n, seed)
    bands = _bands(automaton)
    c_states, c_edits, c_faults, c_out = CEnforcer(automaton, bands).run(
        data["zones"],
        data["scores"],
        data["faults"],
        data["speeds"],
        data["humans"],
        data["commands"],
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
            f"step {i}: C {got} != Python {want}; input verdict={data['verdicts'][i]!r} "
            f"speed={data['speeds'][i]!r} human={h} command={cmd[3 * i : 3 * i + 3]}"
        )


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


def test_c_step_matches_the_python_decision_api() -> None:
    automaton = compile_spec(load_spec(shipped_spec_path()))
    c = CEnforcer(automaton)
    python = Enforcer(automaton, bands=automaton.spec.bands.resolve())
    for verdict, speed, human in [
        (0.01, 8.0, "none"),
        (0.08, 8.0, "none"),
        ("B3", 0.0, "none"),
        (9, 0.0, "none"),
        (0.02, 0.0, "takeover"),
        (0.01, 3.0, "reengage"),
    ]:
        want = python.step(verdict, (0.1, 0.7, 0.0), speed, human)
        got = c.step(verdict, (0.1, 0.7, 0.0), speed, human)
        assert got._replace(reason="") == want._replace(reason=""), (got, want)


def test_c_equals_python_on_a_million_steps_of_the_shipped_spec() -> None:
    assert_same_decisions(compile_spec(load_spec(shipped_spec_path())), 1_000_000, seed=14)


@settings(max_examples=8, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(guard_specs())
def test_c_equals_python_on_generated_specs(spec) -> None:
    assert_same_decisions(compile_spec(spec), 10_000, seed=len(spec.name))


# -- spec language v2 (several signals, speed zones) -------------------------------------------

V2_EXAMPLES = sorted(
    (Path(__file__).resolve().parents[1] / "examples" / "specs").glob("*v2-*.yaml")
)


def _v2_inputs(automaton, n: int, seed: int) -> dict[str, list]:
    """``n`` random v2 steps: per signal a band index (out-of-range ones included), a raw score
    (cut points, non-finite ones included) or nothing (a missing signal); speeds on and around
    every speed cut (unusable ones included); human events and commands as for v1."""
    rng = random.Random(seed)
    cuts = [tuple(s.resolve().cuts) for s in automaton.spec.signals.values()]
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


def assert_same_v2_decisions(automaton, n: int, seed: int) -> int:
    """Drive MultiSignalEnforcer and the C step with the same ``n`` steps; fail on the first
    difference of state, edit, fault flag or the bits of O′. Returns the faulted steps."""
    data = _v2_inputs(automaton, n, seed)
    c_states, c_edits, c_faults, c_out = CEnforcer(automaton).run_signals(
        data["bands"], data["scores"], data["speeds"], data["humans"], data["commands"]
    )
    python = Enforcer(automaton, audit=_NoAudit())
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


@pytest.mark.parametrize("path", V2_EXAMPLES, ids=lambda p: p.stem)
def test_v2_c_compiles_strictly_and_embeds_both_hashes(path: Path, tmp_path: Path) -> None:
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


@pytest.mark.parametrize("path", V2_EXAMPLES, ids=lambda p: p.stem)
def test_v2_c_equals_multi_signal_enforcer_on_1e5_steps(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    faulted = assert_same_v2_decisions(automaton, 100_000, seed=14)
    assert 0 < faulted < 100_000  # the fault paths were exercised, and not only them


def test_v2_c_step_matches_the_python_decision_api() -> None:
    automaton = compile_spec(load_spec(V2_EXAMPLES[-1]))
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
def test_v2_c_equals_python_on_generated_specs(document: dict) -> None:
    automaton = compile_spec(SpecV2.model_validate(document))
    assert_same_v2_decisions(automaton, 5_000, seed=len(document["levels"]))
