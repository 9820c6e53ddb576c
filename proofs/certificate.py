"""Proof certificates: what was proved, about which spec and automaton, and how.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> automaton = compile_spec(spec)
>>> cert = make_certificate(check(automaton), automaton)
>>> cert.result, verify_certificate(cert, automaton)
('proved', True)
>>> print(cert.method.split("; ")[0])  # doctest: +NORMALIZE_WHITESPACE
exhaustive enumeration of the reachable states x the complete input alphabet
(signal novelty N, B1, B1+, B2, B3 or fault x speed zone speed<=0.5, speed>0.5 x human event
none, takeover, reengage: 36 symbols) of the compiled networkx graph
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict

from deepguard.enforcer import Automaton
from deepguard.specs import HUMAN_EVENTS
from deepguard.specs.tool import __version__

from .checker import CheckReport, check
from .errors import CertificateError

#: The method of a certificate made without its automaton (the alphabet is then not spelled out).
METHOD = (
    "exhaustive enumeration of the reachable states x the complete input alphabet "
    "of the compiled networkx graph; breadth-first search for shortest counterexamples"
)


def describe_alphabet(automaton: Automaton) -> str:
    """The input alphabet the checker enumerates, factor by factor, and its size: every
    signal's band or fault, the speed zone and the human event.

    >>> from pathlib import Path
    >>> from deepguard.enforcer import compile_spec
    >>> from deepguard.specs import load_spec
    >>> spec = load_spec(Path("examples/specs/v2-speed-dependent.yaml"))
    >>> print(describe_alphabet(compile_spec(spec)))  # doctest: +NORMALIZE_WHITESPACE
    signal novelty N, B1, B2, B3 or fault x speed zone speed<=0.5, speed=0.5..10, speed=10..15,
    speed>15 x human event none, takeover, reengage: 60 symbols
    """
    factors = [
        f"signal {name} {', '.join(zones)} or fault"
        for name, zones in zip(automaton.signals, automaton.signal_zones)
    ]
    cuts = automaton.speed_cuts
    zones = [f"speed<={cuts[0]:g}"]
    zones += [f"speed={lo:g}..{hi:g}" for lo, hi in zip(cuts, cuts[1:])]
    zones.append(f"speed>{cuts[-1]:g}")
    factors.append(f"speed zone {', '.join(zones)}")
    factors.append(f"human event {', '.join(HUMAN_EVENTS)}")
    return f"{' x '.join(factors)}: {len(automaton.alphabet)} symbols"


def method_for(automaton: Automaton) -> str:
    """The method text of a certificate for ``automaton``: :data:`METHOD` with its alphabet."""
    return METHOD.replace("input alphabet ", f"input alphabet ({describe_alphabet(automaton)}) ")


class CertifiedProperty(BaseModel):
    """One property in a certificate."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    id: str
    catalogue: str
    statement: str
    result: Literal["proved", "violated"]
    cases: int
    message: str = ""
    counterexample: tuple[tuple[str, str, str, str], ...] = ()


class Certificate(BaseModel):
    """A JSON certificate (``deepguard check SPEC --certificate FILE``)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    tool: str = "deepguard-rt"
    tool_version: str
    spec_name: str
    spec_sha256: str
    automaton_sha256: str
    states: int
    reachable_states: int
    symbols: int
    method: str = METHOD
    result: Literal["proved", "violated"]
    properties: tuple[CertifiedProperty, ...]
    warnings: tuple[str, ...] = ()
    created: str

    def write(self, path: str | Path) -> None:
        """Write as indented JSON."""
        Path(path).write_text(self.model_dump_json(indent=2) + "\n", encoding="utf-8")

    @classmethod
    def read(cls, path: str | Path) -> Certificate:
        """Read a certificate written by :meth:`write`."""
        return cls.model_validate(json.loads(Path(path).read_text(encoding="utf-8")))


def make_certificate(report: CheckReport, automaton: Automaton | None = None) -> Certificate:
    """Turn a :class:`CheckReport` into a certificate.

    With the ``automaton`` the report is about, the method names its input alphabet
    (:func:`describe_alphabet`); an automaton the report is not about raises
    :class:`~deepguard.proofs.CertificateError`.
    """
    if automaton is not None and automaton.sha256() != report.automaton_sha256:
        raise CertificateError("the report is about another automaton (sha256 differs)")
    return Certificate(
        method=METHOD if automaton is None else method_for(automaton),
        tool_version=__version__,
        spec_name=report.spec_name,
        spec_sha256=report.spec_sha256,
        automaton_sha256=report.automaton_sha256,
        states=report.states,
        reachable_states=report.reachable,
        symbols=report.symbols,
        result="proved" if report.holds else "violated",
        properties=tuple(
            CertifiedProperty(
                id=r.id,
                catalogue=r.property.catalogue,
                statement=r.property.statement,
                result="proved" if r.holds else "violated",
                cases=r.cases,
                message=r.message,
                counterexample=tuple(tuple(step) for step in r.trace),
            )
            for r in report.results
        ),
        warnings=tuple(w.render() for w in report.warnings),
        created=_dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
    )


def verify_certificate(certificate: Certificate, automaton: Automaton) -> bool:
    """True when ``certificate`` covers exactly this spec and automaton and re-checking agrees.

    Raises :class:`~deepguard.proofs.CertificateError` on a hash mismatch.
    """
    if certificate.spec_sha256 != automaton.spec.sha256():
        raise CertificateError("certificate was issued for another spec (sha256 differs)")
    if certificate.automaton_sha256 != automaton.sha256():
        raise CertificateError("certificate was issued for another automaton (sha256 differs)")
    report = check(automaton, [p.id for p in certificate.properties])
    return all(
        (r.holds and p.result == "proved") or (not r.holds and p.result == "violated")
        for r, p in zip(report.results, certificate.properties)
    )
