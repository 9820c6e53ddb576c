"""deepguard.testing: the public hypothesis strategies and runtime-property helpers.

The helpers pass on ``Enforcer.step`` for every shipped spec and every example spec that
proves; on the hand-broken example specs they catch the runtime-visible defect each one names;
they find the bug of deliberately wrong adapters within hypothesis' default example budget
(100); and the README section "Verify your guard with hypothesis" runs here, code block by code
block, its printed counterexample compared with the one the README shows.
"""

from __future__ import annotations

import contextlib
import io
import re
import subprocess
import sys
from pathlib import Path

import hypothesis
import pytest

from deepguard.enforcer import Command, Enforcer
from deepguard.proofs import check
from deepguard.specs import SHIPPED_SPECS
from deepguard.specs.tool import install_command
from deepguard.testing import (
    MISSING_HYPOTHESIS,
    PROPERTIES,
    GuardPropertyError,
    StepInput,
    as_automaton,
    assert_trace,
    check_guard,
    guard_automaton,  # noqa: F401 - the plugin's fixtures, imported instead of pytest_plugins
    guard_spec,  # noqa: F401
    judge_trace,
)

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted(p for p in (ROOT / "examples" / "specs").glob("*.yaml") if p.stem != "malformed")
#: The runtime property that catches each hand-broken example spec (the catalogue entry it
#: violates is the spec's first line).
CAUGHT_BY = {
    "broken-b2-stays-in-l1": "reaction",
    "broken-early-recovery": "dwell",
    "broken-fault-as-nominal": "fail_safe",
    "broken-fault-below-top": "fail_safe",
    "broken-heals-forever": "reaction",
    "broken-ignores-takeover": "takeover",
    "broken-keeps-throttle": "reaction",
    "broken-manual-without-takeover": "reaction",
    "broken-never-hands-over": "handover",
    "broken-v2-speed-alone": "transparency",
}
#: Broken examples whose defect the runtime judges cannot see: they take the spec as the truth
#: (docs/testing.md), and these specs are unsafe as written (issue 19), so only the exhaustive
#: checker rejects them (tests/test_unsafe_specs.py). ``broken-heal-forgets`` and
#: ``broken-reengage-cancels-latch`` are overrides the judges could see, but only on input
#: sequences (a long B1/N alternation; B3 at speed, then a re-engage while in the top level)
#: that the random search draws too rarely to be a reliable test.
SPEC_DEFECTS = {
    "broken-unread-signal": "decisive_signals",
    "broken-brakes-only-slow": "escalation_order",
    "broken-handover-without-brake": "handover_brakes",
    "broken-fault-only-level": "reachability",
    "broken-cut-beyond-limit": "measured_cuts",
    "broken-heal-forgets": "bounded_healing",
    "broken-reengage-cancels-latch": "handover_exit",
}
#: Hypothesis' default example budget, no saved examples: each bug is found from scratch.
DEFAULT_BUDGET = hypothesis.settings(
    max_examples=100, deadline=None, database=None, report_multiple_bugs=False, derandomize=True
)
FAST = hypothesis.settings(max_examples=40, deadline=None, database=None)


def enforcer_step(spec: object) -> tuple[Enforcer, object]:
    automaton = as_automaton(spec)  # type: ignore[arg-type]
    enforcer = Enforcer(automaton)
    return enforcer, automaton


@pytest.mark.parametrize("name", SHIPPED_SPECS)
def test_the_helpers_pass_on_the_enforcer_of_every_shipped_spec(name: str) -> None:
    enforcer, automaton = enforcer_step(name)
    if automaton.spec.resume is not None:  # not modelled yet: refused, never judged wrongly
        with pytest.raises(ValueError, match="resume: rule"):
            check_guard(lambda i: enforcer.step(*i), automaton, reset=enforcer.reset)
        return
    check_guard(lambda i: enforcer.step(*i), automaton, reset=enforcer.reset, settings=FAST)


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: p.stem)
def test_the_helpers_pass_on_proved_example_specs_and_catch_the_broken_ones(path: Path) -> None:
    enforcer, automaton = enforcer_step(path)
    if automaton.spec.resume is not None:  # not modelled yet: refused, never judged wrongly
        with pytest.raises(ValueError, match="resume: rule"):
            check_guard(lambda i: enforcer.step(*i), automaton, reset=enforcer.reset)
        return
    if check(automaton).holds:
        assert path.stem not in CAUGHT_BY
        check_guard(lambda i: enforcer.step(*i), automaton, reset=enforcer.reset, settings=FAST)
        return
    if path.stem in SPEC_DEFECTS:
        assert SPEC_DEFECTS[path.stem] in check(automaton).violated
        return
    prop = CAUGHT_BY[path.stem]  # the other broken examples' defects are visible at run time
    # the search runs in a fresh interpreter: in the full suite's process (CI), the same
    # derandomized search missed broken-ignores-takeover, which it finds in a process of its
    # own (an order dependence not yet understood: see the issue-22 session note)
    found = _search_in_a_fresh_process(path, prop)
    assert found["properties"] == [prop]
    assert "trace from a fresh guard" in found["message"]


def _search_in_a_fresh_process(path: Path, prop: str) -> dict:
    """The broken-example search of the test above, run by a new Python interpreter."""
    import json
    import subprocess
    import sys

    script = f"""
import json, hypothesis
from deepguard.enforcer import Enforcer
from deepguard.errors import GuardPropertyError
from deepguard.testing import as_automaton, check_guard
automaton = as_automaton({str(path)!r})
enforcer = Enforcer(automaton)
budget = hypothesis.settings(max_examples=500, deadline=None, database=None,
                             report_multiple_bugs=False, derandomize=True)
try:
    check_guard(lambda i: enforcer.step(*i), automaton, reset=enforcer.reset,
                properties=[{prop!r}], settings=budget)
    print(json.dumps({{"properties": [], "message": ""}}))
except GuardPropertyError as exc:
    print(json.dumps({{"properties": sorted({{v.property for v in exc.violations}}),
                      "message": str(exc)}}))
"""
    out = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, timeout=300, check=True
    )
    return json.loads(out.stdout.strip().splitlines()[-1])


class KmhGuard:
    """An adapter for a car that reports km/h (``wrong``: converted the wrong way round)."""

    def __init__(self, wrong: bool) -> None:
        self.enforcer = Enforcer(as_automaton("deepguard"))
        self.factor = 3.6 if wrong else 1 / 3.6

    def reset(self) -> None:
        self.enforcer.reset()

    def __call__(self, inputs: StepInput) -> object:
        speed_kmh = inputs.speed * 3.6
        speed = speed_kmh * self.factor
        return self.enforcer.step(inputs.verdicts, inputs.command, speed, inputs.human)


def test_the_helpers_find_a_wrong_speed_conversion_in_the_default_budget() -> None:
    check_guard(KmhGuard(wrong=False), "deepguard", settings=FAST)
    with pytest.raises(GuardPropertyError) as caught:
        check_guard(KmhGuard(wrong=True), "deepguard", settings=DEFAULT_BUDGET)
    print(caught.value)
    error = caught.value
    assert [v.property for v in error.violations][:1] == ["handover"]
    assert len(error.trace) == 2  # shrunk: the top band, then a stop the guard misreads
    assert "[stopped]" in str(error).splitlines()[-1]


def test_the_helpers_find_a_dropped_brake_floor_in_the_default_budget() -> None:
    enforcer = Enforcer(as_automaton("deepguard-aware"))

    def drops_the_brake(inputs: StepInput) -> Command:
        return enforcer.step(*inputs).command._replace(brake=inputs.command.brake)

    with pytest.raises(GuardPropertyError) as caught:
        check_guard(
            drops_the_brake, "deepguard-aware", reset=enforcer.reset, settings=DEFAULT_BUDGET
        )
    print(caught.value)
    assert {v.property for v in caught.value.violations} & {"reaction", "fail_safe", "dwell"}
    assert len(caught.value.trace) == 1


def test_the_judge_reads_one_trace_deterministically() -> None:
    automaton = as_automaton("deepguard")
    calm = StepInput({"novelty": 0.01}, Command(0.2, 0.7, 0.1), 8.0)
    fault = StepInput({"novelty": float("nan")}, Command(0.2, 0.7, 0.1), 8.0)
    assert judge_trace(automaton, [calm], [Command(0.2, 0.7, 0.1)]) == []
    assert [v.property for v in judge_trace(automaton, [calm], [(0.2, 0.5, 0.1)])] == [
        "transparency"
    ]
    assert [v.property for v in judge_trace(automaton, [calm], [(0.0, 0.7, 0.1)])] == [
        "restriction",
        "transparency",
    ]
    found = judge_trace(automaton, [fault], [(0.2, 0.7, 0.1)], properties=["fail_safe"])
    assert [(v.property, v.step) for v in found] == [("fail_safe", 0)]
    assert judge_trace(automaton, [fault], [(0.2, 0.0, 0.8)], properties=["fail_safe"]) == []
    takeover = StepInput({"novelty": "B3"}, Command(0.2, 0.7, 0.0), 8.0, "takeover")
    assert judge_trace(automaton, [takeover], [(0.2, 0.7, 0.0)]) == []
    assert [v.property for v in judge_trace(automaton, [takeover], [(0.2, 0.0, 0.8)])] == [
        "takeover"
    ]


def test_a_trace_fails_with_the_steps_printed() -> None:
    enforcer = Enforcer(as_automaton("deepguard"))
    steps = [StepInput({"novelty": "B2"}, Command(0.0, 0.9, 0.0), 8.0)]
    with pytest.raises(GuardPropertyError, match=r"(?s)reaction @ step 0.*>>  0  novelty='B2'"):
        assert_trace(lambda i: Command(*i.command), "deepguard", steps, reset=enforcer.reset)


def test_misuse_is_reported_before_hypothesis_starts() -> None:
    with pytest.raises(ValueError, match="unknown properties"):
        check_guard(lambda i: i.command, "deepguard", reset=lambda: None, properties=["nope"])
    with pytest.raises(TypeError, match="reset="):
        check_guard(lambda i: i.command, "deepguard")
    assert set(PROPERTIES) >= {"restriction", "transparency", "reaction", "fail_safe"}


@pytest.mark.parametrize(
    "guard_spec", ["deepguard", str(ROOT / "examples/specs/v2-two-signals.yaml")], indirect=True
)
def test_the_guard_spec_fixture_takes_a_name_or_a_path(guard_spec, guard_automaton) -> None:  # noqa: F811
    assert guard_automaton.spec == guard_spec
    enforcer = Enforcer(guard_automaton)
    check_guard(
        lambda i: enforcer.step(*i),
        guard_automaton,
        reset=enforcer.reset,
        properties=["restriction"],
        settings=hypothesis.settings(FAST, max_examples=5),
    )


def test_the_plugin_registers_the_guard_spec_marker(pytester: pytest.Pytester) -> None:
    pytester.makeconftest('pytest_plugins = ["deepguard.testing"]\n')
    pytester.makepyfile(
        """
        import pytest

        @pytest.mark.guard_spec("deepguard-calibrated")
        def test_marked(guard_spec, guard_automaton):
            assert guard_spec.signals["novelty"].scale == "far"
            assert guard_automaton.spec is guard_spec

        def test_unmarked(guard_spec):
            pass
        """
    )
    result = pytester.runpytest_subprocess("--strict-markers", "-p", "no:cacheprovider")
    result.assert_outcomes(passed=1, errors=1)
    result.stdout.fnmatch_lines(["*guard_spec needs a spec*"])


def test_importing_without_hypothesis_names_the_extra() -> None:
    code = (
        "import sys; sys.modules['hypothesis'] = None\n"
        "import deepguard, deepguard.specs, deepguard.enforcer, deepguard.proofs\n"
        "try:\n"
        "    import deepguard.testing\n"
        "except ImportError as exc:\n"
        "    print(type(exc).__name__, exc)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == f"ModuleNotFoundError {MISSING_HYPOTHESIS}"
    assert install_command("test") in out.stdout and "deepguard-rt[" not in out.stdout
    code = "import sys, deepguard; deepguard.Enforcer; print('hypothesis' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# -- the README section runs here ------------------------------------------------------------
def readme_section() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start = text.index("## Verify your guard with hypothesis")
    end = text.index("\n## ", start + 1)
    return text[start:end]


def test_the_readme_section_runs_and_shows_what_it_prints(monkeypatch) -> None:
    section = readme_section()
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    (shown,) = re.findall(r"```text\n(.*?)```", section, re.S)
    assert len(blocks) == 2
    monkeypatch.chdir(ROOT)  # the README's paths are relative to the repository root
    namespace: dict[str, object] = {"__name__": "readme"}
    printed = io.StringIO()
    for block in blocks:
        exec(compile(block, "README.md", "exec"), namespace)  # noqa: S102 - the README's code
    tests = [name for name in namespace if name.startswith("test_")]
    assert tests == ["test_my_guard_keeps_the_properties", "test_the_wrong_adapter_is_caught"]
    with contextlib.redirect_stdout(printed):
        for name in tests:
            namespace[name]()  # type: ignore[operator]
    actual, expected = printed.getvalue().splitlines(), shown.splitlines()

    # the drawn values may differ from the README's: the header and the violation are compared
    # up to step numbers, the trace by its violating last step
    def steps(line: str) -> str:
        return re.sub(r"\d+ step\(s\)|step \d+", "step N", line)

    assert [steps(line) for line in actual[:3]] == [steps(line) for line in expected[:3]]
    for trace in (actual, expected):
        assert trace[-1].startswith(">>") and "[stopped]" in trace[-1]
        assert "[spec: DISENGAGED, needs " in trace[-1] and "hand-over request" in trace[-1]
