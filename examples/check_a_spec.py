"""Compile a spec, prove the property catalogue, write a certificate, and see the hand-broken
specs rejected, each with the property it violates and a shortest counterexample trace.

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

for path in sorted((Path(__file__).parent / "specs").glob("broken-*.yaml")):
    report = check(compile_spec(load_spec(path)))
    print(f"\n{path.name} violates: {', '.join(report.violated)}")
    print(report.result(report.violated[0]).render())
    for warning in report.warnings:
        print(warning.render())
