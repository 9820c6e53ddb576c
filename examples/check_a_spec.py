"""Compile a spec, prove the property catalogue, write a certificate, and see the hand-broken
specs rejected, each with the property it violates and a shortest counterexample trace; then
the same for a v2 (two-signal) spec, stepped with a mapping signal → score.

Run: ``python examples/check_a_spec.py``
"""

from pathlib import Path

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.proofs import check, make_certificate
from deepguard.specs import load_spec, shipped_spec_path

SPECS = Path(__file__).parent / "specs"

automaton = compile_spec(load_spec(shipped_spec_path("deepguard")))
report = check(automaton)
for result in report.results:
    print(result.render())
certificate = make_certificate(report, automaton)
print(f"certificate: {certificate.result} for automaton {certificate.automaton_sha256[:16]}")
print(f"  method: {certificate.method}")

for path in sorted(SPECS.glob("broken-*.yaml")):
    report = check(compile_spec(load_spec(path)))
    print(f"\n{path.name} violates: {', '.join(report.violated)}")
    print(report.result(report.violated[0]).render())
    for warning in report.warnings:
        print(warning.render())

# -- a v2 spec: novelty x uncertainty, four levels ----------------------------------------------
automaton = compile_spec(load_spec(SPECS / "v2-two-signals.yaml"))
report = check(automaton)
print(
    f"\n{report.spec_name}: {report.states} states x {report.symbols} symbols, "
    f"{sum(r.holds for r in report.results)}/{len(report.results)} properties proved"
)
certificate = make_certificate(report, automaton)
print(f"certificate: {certificate.result}; method: {certificate.method}")

# Step it: one mapping signal -> verdict (a raw score here) per control step.
enforcer = Enforcer(automaton)
for verdicts in (
    {"novelty": 0.01, "uncertainty": 0.10},  # both nominal: O' = O
    {"novelty": 0.06, "uncertainty": 0.10},  # novelty alone in B2: slow
    {"novelty": 0.06, "uncertainty": 0.40},  # both in B2: they agree
    {"novelty": 0.01},  # uncertainty missing: that signal's fault, the fail-safe
):
    d = enforcer.step(verdicts, (0.0, 0.7, 0.0), 8.0)
    print(f"{verdicts} -> {d.state:<10} O'={tuple(d.command)} fault={d.fault}")
