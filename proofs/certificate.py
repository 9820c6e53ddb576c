"""Proof certificates: what was proved, about which spec and automaton, and how.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> spec = load_spec(shipped_spec_path())
>>> automaton = compile_spec(spec)
>>> cert = make_certificate(check(automaton))
>>> cert.result, verify_certificate(cert, automaton)
('proved', True)
"""

from __future__ import annotations

import datetime as _dt
import json
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict

from deepguard.enforcer import Automaton
from deepguard.specs import CertificateError

from .checker import CheckReport, check

METHOD = (
    "exhaustive enumeration of the reachable states x the complete input alphabet "
    "(band zone, vehicle stopped, human event, monitor fault) of the compiled networkx graph; "
    "breadth-first search for shortest counterexamples"
)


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


def make_certificate(report: CheckReport) -> Certificate:
    """Turn a :class:`CheckReport` into a certificate."""
    from deepguard import __version__

    return Certificate(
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

    Raises :class:`~deepguard.specs.CertificateError` on a hash mismatch.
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
