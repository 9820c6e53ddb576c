"""Verify your own guard with hypothesis: strategies for a spec's step inputs, and the
catalogue's runtime properties judged on *any* ``step(inputs)`` callable — your own wrapper
around the enforcer (speed conversion, signal mapping, hand-over code), not only
:meth:`Enforcer.step <deepguard.enforcer.Enforcer.step>`.

hypothesis is a test dependency: the ``test`` extra (from a checkout,
``pip install -e ".[test]"``). ``import deepguard`` never imports this module (nor
hypothesis). The exhaustive checker (:func:`deepguard.proofs.check`) *proves* the compiled
automaton; this module *samples* the code around it, against the spec's own semantics
(docs/testing.md).

>>> from deepguard.enforcer import Enforcer, compile_spec
>>> from deepguard.specs import load_spec, shipped_spec_path
>>> automaton = compile_spec(load_spec(shipped_spec_path("deepguard")))
>>> enforcer = Enforcer(automaton)
>>> check_guard(lambda inputs: enforcer.step(*inputs), automaton, reset=enforcer.reset,
...             settings=hypothesis.settings(max_examples=20, deadline=None))

A :class:`StepInput` unpacks into ``Enforcer.step``'s arguments: ``verdicts`` (signal ->
band name, band index, raw score or :class:`~deepguard.specs.Verdict`), ``command`` O,
``speed`` (m/s, the spec's unit) and ``human``. The step may return O′ (three numbers) or a
:class:`~deepguard.enforcer.Decision` (then its ``warning`` and ``handover`` flags are judged
too).

The package: :mod:`~deepguard.testing.inputs` (step inputs, strategies),
:mod:`~deepguard.testing.judge` (the spec's semantics, the violations),
:mod:`~deepguard.testing.runner` (running a guard, the shrunk trace).

For pytest, ``pytest_plugins = ["deepguard.testing"]`` (in your top-level ``conftest.py`` or
test module) adds the fixtures ``guard_spec`` and ``guard_automaton``: parametrize
``guard_spec`` indirectly with paths or shipped names, or mark the test
``@pytest.mark.guard_spec("my-guard.yaml")``.
"""

from __future__ import annotations

from typing import Any

from deepguard.specs.tool import install_command

#: What importing this module without hypothesis says.
MISSING_HYPOTHESIS = (
    f"deepguard.testing needs hypothesis (a test dependency): {install_command('test')}"
)

try:
    import hypothesis
except ImportError as exc:  # ModuleNotFoundError, or hypothesis blocked in sys.modules
    raise ModuleNotFoundError(MISSING_HYPOTHESIS, name="hypothesis") from exc

from deepguard.enforcer import Automaton  # noqa: E402 - hypothesis is checked first
from deepguard.specs import GuardSpec  # noqa: E402

from .inputs import (  # noqa: E402
    FORMS,
    StepInput,
    Violation,
    as_automaton,
    commands,
    input_sequences,
    signal_verdicts,
    speeds,
    step_inputs,
)
from .judge import PROPERTIES, judge_trace  # noqa: E402
from .runner import GuardPropertyError, assert_trace, check_guard  # noqa: E402

__all__ = [
    "FORMS",
    "MISSING_HYPOTHESIS",
    "PROPERTIES",
    "GuardPropertyError",
    "StepInput",
    "Violation",
    "as_automaton",
    "assert_trace",
    "check_guard",
    "commands",
    "hypothesis",
    "input_sequences",
    "judge_trace",
    "signal_verdicts",
    "speeds",
    "step_inputs",
]


# -- pytest fixtures (``pytest_plugins = ["deepguard.testing"]``) ------------------------------
try:
    import pytest
except ImportError:  # pragma: no cover - hypothesis without pytest
    pytest = None  # type: ignore[assignment]

if pytest is not None:

    def pytest_configure(config: Any) -> None:
        """Register the ``guard_spec`` marker (when loaded as a plugin)."""
        config.addinivalue_line(
            "markers", "guard_spec(spec): the spec (path or shipped name) of the guard_spec fixture"
        )

    @pytest.fixture()
    def guard_spec(request: Any) -> GuardSpec:
        """The spec under test: ``request.param`` (indirect parametrization) or the
        ``guard_spec`` marker's argument, a path or a shipped name."""
        source = getattr(request, "param", None)
        if source is None:
            marker = request.node.get_closest_marker("guard_spec")
            if marker is None or not marker.args:
                pytest.fail(
                    "guard_spec needs a spec: @pytest.mark.guard_spec('my-guard.yaml') or "
                    "@pytest.mark.parametrize('guard_spec', [...], indirect=True)"
                )
            source = marker.args[0]
        if isinstance(source, GuardSpec):
            return source
        return as_automaton(source).spec

    @pytest.fixture()
    def guard_automaton(guard_spec: GuardSpec) -> Automaton:
        """The compiled automaton of ``guard_spec`` (compiled once per spec)."""
        return as_automaton(guard_spec)
