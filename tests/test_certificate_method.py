"""A certificate says how it was proved: the method names the automaton's real input alphabet
(v1: band × stopped × human × fault; v2: every signal's bands or fault × speed zones × human)."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from deepguard.enforcer import compile_spec
from deepguard.proofs import Certificate, CertificateError, check, make_certificate
from deepguard.proofs.certificate import METHOD, describe_alphabet
from deepguard.specs import load_spec, shipped_spec_path

ROOT = Path(__file__).resolve().parents[1]
SPECS = [
    shipped_spec_path(),
    ROOT / "examples" / "specs" / "v2-two-signals.yaml",
    ROOT / "examples" / "specs" / "v2-speed-dependent.yaml",
]


def _factor_sizes(alphabet: str) -> list[int]:
    """How many values each ' x '-separated factor lists ('or fault' counts as one more)."""
    body = alphabet.rsplit(": ", 1)[0]
    return [len(f.split(", ")) + f.endswith(" or fault") for f in body.split(" x ")]


@pytest.mark.parametrize("path", SPECS, ids=lambda p: p.stem)
def test_the_method_spells_out_the_alphabet_the_checker_enumerated(path: Path) -> None:
    automaton = compile_spec(load_spec(path))
    certificate = make_certificate(check(automaton), automaton)
    alphabet = describe_alphabet(automaton)
    assert f"({alphabet})" in certificate.method
    assert alphabet.endswith(f": {len(automaton.alphabet)} symbols")
    assert math.prod(_factor_sizes(alphabet)) == len(automaton.alphabet) == certificate.symbols
    for name in getattr(automaton, "signals", ()):
        assert f"signal {name} " in alphabet


def test_a_v2_method_names_signals_and_speed_zones_not_the_v1_alphabet() -> None:
    automaton = compile_spec(load_spec(SPECS[1]))
    method = make_certificate(check(automaton), automaton).method
    assert "signal novelty N, B1, B2, B3 or fault x signal uncertainty" in method
    assert "speed zone speed<=0.5, speed>0.5" in method
    assert not re.search("band zone|monitor fault|vehicle stopped", method)


def test_a_certificate_for_another_automaton_is_refused_and_one_without_stays_generic(
    tmp_path: Path,
) -> None:
    v1, v2 = (compile_spec(load_spec(p)) for p in SPECS[:2])
    with pytest.raises(CertificateError, match="another automaton"):
        make_certificate(check(v1), v2)
    plain = make_certificate(check(v1))
    assert plain.method == METHOD
    full = make_certificate(check(v1), v1)
    full.write(tmp_path / "c.json")
    assert Certificate.read(tmp_path / "c.json").method == full.method != METHOD
