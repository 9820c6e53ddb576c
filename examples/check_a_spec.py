"""Compile a spec, prove the property catalogue, write a certificate, and see a broken spec
rejected with a counterexample trace.

Run: ``python examples/check_a_spec.py``
"""

from pathlib import Path

from deepguard.enforcer import compile_spec
from deepguard.proofs import check, make_certificate
from deepguard.specs import load_spec, shipped_spec_path

automaton = compile_spec(load_spec(shipped_spec_path("deepguard")))
report = check(automaton)
for result in report.results:
    print(result.render())
certificate = make_certificate(report)
print(f"certificate: {certificate.result} for automaton {certificate.automaton_sha256[:16]}")

broken = load_spec(Path(__file__).parent / "specs" / "broken-keeps-throttle.yaml")
report = check(compile_spec(broken))
print("\nbroken spec violates:", ", ".join(report.violated))
print(report.result("same_step_reaction").render())
