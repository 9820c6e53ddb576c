"""Machine-checked evidence for enforcer automata: the property catalogue, the exhaustive
checker with shortest counterexamples, certificates, and mutation testing of the checker.

>>> from deepguard.enforcer import compile_spec
>>> from deepguard.proofs import check
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> check(compile_spec(load_spec(shipped_spec_path()))).violated
()

"Monotone" here means escalation order (L1 -> L2 -> L3, never down while the anomaly lasts),
not the runtime-enforcement sense of "never retracts emitted output".
"""

from .certificate import Certificate, CertifiedProperty, make_certificate, verify_certificate
from .checker import (
    CATALOGUE,
    PROPERTY_IDS,
    CheckReport,
    CheckWarning,
    Property,
    PropertyResult,
    TraceStep,
    check,
    prove,
    render_trace,
)
from .errors import CertificateError, ProofError
from .mutation import Mutant, MutationReport, enumerate_mutants, run_mutation_campaign
from .oracle import Oracle, violations

__all__ = [
    "CATALOGUE",
    "PROPERTY_IDS",
    "Certificate",
    "CertificateError",
    "CertifiedProperty",
    "CheckReport",
    "CheckWarning",
    "Mutant",
    "MutationReport",
    "Oracle",
    "ProofError",
    "Property",
    "PropertyResult",
    "TraceStep",
    "check",
    "prove",
    "enumerate_mutants",
    "make_certificate",
    "render_trace",
    "run_mutation_campaign",
    "verify_certificate",
    "violations",
]
