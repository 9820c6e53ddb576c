"""Issue 19, "a proved guard is a safe guard": a corpus of deliberately unsafe specs that
``deepguard check`` must reject, and unusual but valid specs it must still prove.

Every file of ``tests/fixtures/unsafe-specs`` opens with ``# expect: <property>[, ...]``: the
properties the checker must report as violated (others may be violated as well). The files
are grouped by the class of design error their name starts with (``c1`` ... ``c7``):

* c1 a dangerous signal that never stops the car (``decisive_signals``);
* c2 escalation that weakens with speed or more evidence (``escalation_order``,
  ``level_response``);
* c3 actions that do nothing or too little (``absolute_floors``, ``levels_restrict``,
  ``handover_brakes``);
* c4 flicker, dwell and intermittent anomalies (``dwell_floor``, ``bounded_healing``);
* c5 levels reachable only through a fault (``reachability``);
* c6 MANUAL and re-engagement (``reengage_safe``, ``handover_exit``, ``level_response``);
* c7 cuts beyond the requirement they measure (``measured_cuts``).

Every file of ``tests/fixtures/unusual-specs`` must be proved (exit 0). Both corpora are also
checked with SPIN; one spec per class (:data:`SPIN_FAST`) runs by default, the rest are
``slow`` (``pytest -m slow tests/test_unsafe_specs.py``). The three holes this corpus found
were closed (issue 19): no unsafe spec here is proved.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from deepguard.cli import EXIT_OK, EXIT_VIOLATED, main
from deepguard.enforcer import Enforcer, compile_spec
from deepguard.proofs import PROPERTY_IDS
from deepguard.proofs.spin import spin_available
from deepguard.specs import load_spec, shipped_spec_path

ROOT = Path(__file__).resolve().parents[1]
UNSAFE = sorted((ROOT / "tests" / "fixtures" / "unsafe-specs").glob("*.yaml"))
UNUSUAL = sorted((ROOT / "tests" / "fixtures" / "unusual-specs").glob("*.yaml"))
CLASSES = ("c1", "c2", "c3", "c4", "c5", "c6", "c7")
#: The one unsafe spec per class whose SPIN check runs in the default (fast) suite.
SPIN_FAST = {
    "c1-v2-drift-warns-unless-unfamiliar.yaml",
    "c2-v2-override-caution-at-speed.yaml",
    "c3-v2-speed-reduction-full-throttle.yaml",
    "c4-v1-heal-forgets-after-one-calm.yaml",
    "c5-v2-contradictory-fault-level.yaml",
    "c6-v1-reengage-b3-nominal.yaml",
    "c7-v2-cte-cut-at-limit.yaml",
}
#: The one unusual spec whose SPIN check runs in the default suite.
SPIN_FAST_UNUSUAL = {"u4-v2-quick-warning-latched-brake.yaml"}
needs_spin = pytest.mark.skipif(not spin_available(), reason="SPIN is not installed")
_EXPECT = re.compile(r"^# expect: ([a-z_]+(?:, [a-z_]+)*)$")


def expected(path: Path) -> tuple[str, ...]:
    """The properties the first line of an unsafe spec names."""
    match = _EXPECT.match(path.read_text().splitlines()[0])
    assert match, f"{path.name}: the first line must be '# expect: <property>[, ...]'"
    return tuple(match.group(1).split(", "))


def violated(output: str) -> set[str]:
    """The property ids ``deepguard check`` printed as violated."""
    return set(re.findall(r"^VIOLATED\s+(\w+)", output, flags=re.MULTILINE))


def _params(paths: list[Path], fast: set[str] | None = None) -> list[object]:
    """One parameter per spec; with ``fast``, a spec not in it is marked slow."""
    params = []
    for path in paths:
        marks = []
        if fast is not None and path.name not in fast:
            marks.append(pytest.mark.slow)
        params.append(pytest.param(path, id=path.name, marks=marks))
    return params


def test_the_corpus_covers_every_class_in_both_languages() -> None:
    """Several shapes per class, and both spec versions wherever the language allows."""
    for cls in CLASSES:
        members = [p.name for p in UNSAFE if p.name.startswith(f"{cls}-")]
        assert len(members) >= 3, (cls, members)
    for cls in ("c1", "c2", "c3", "c4", "c5", "c6"):
        assert any(p.name.startswith(f"{cls}-v1-") for p in UNSAFE), cls
        assert any(p.name.startswith(f"{cls}-v2-") for p in UNSAFE), cls
    assert {p.name for p in UNSAFE} >= SPIN_FAST
    assert len(UNUSUAL) >= 10


@pytest.mark.parametrize("path", UNSAFE, ids=lambda p: p.name)
def test_every_fixture_names_catalogue_properties(path: Path) -> None:
    """The ``# expect:`` line names properties of the catalogue, and a reason follows it."""
    assert set(expected(path)) <= set(PROPERTY_IDS)
    assert path.read_text().splitlines()[1].startswith("# Unsafe: ")


@pytest.mark.parametrize("path", _params(UNSAFE))
def test_an_unsafe_spec_is_rejected(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The built-in checker exits 1 and names every expected property as violated."""
    rc = main(["check", str(path)])
    out = capsys.readouterr().out
    assert rc == EXIT_VIOLATED, out
    missing = set(expected(path)) - violated(out)
    assert not missing, f"not reported as violated: {sorted(missing)}\n{out}"


@pytest.mark.parametrize("path", UNUSUAL, ids=lambda p: p.name)
def test_an_unusual_spec_is_proved(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The built-in checker proves every unusual but valid spec."""
    rc = main(["check", str(path)])
    out = capsys.readouterr().out
    assert rc == EXIT_OK, out
    assert not violated(out)


@needs_spin
@pytest.mark.parametrize("path", _params(UNSAFE, SPIN_FAST))
def test_an_unsafe_spec_is_rejected_by_spin(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """SPIN exits 1 and names every expected property as violated."""
    rc = main(["check", str(path), "--engine", "spin"])
    out = capsys.readouterr().out
    assert rc == EXIT_VIOLATED, out
    missing = set(expected(path)) - violated(out)
    assert not missing, f"not reported as violated by SPIN: {sorted(missing)}\n{out}"


@needs_spin
@pytest.mark.parametrize("path", _params(UNUSUAL, SPIN_FAST_UNUSUAL))
def test_an_unusual_spec_is_proved_by_spin(path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """SPIN proves every unusual but valid spec."""
    rc = main(["check", str(path), "--engine", "spin"])
    out = capsys.readouterr().out
    assert rc == EXIT_OK, out


def _alternate(enforcer: Enforcer, frames: int) -> list[bool]:
    """Feed a B1 / N alternation (scores 0.052 and 0.0) at 10 m/s; the warning of each step."""
    return [
        enforcer.step(0.052 if i % 2 == 0 else 0.0, (0.0, 0.5, 0.0), 10.0).warning
        for i in range(frames)
    ]


def test_the_paper_spec_warns_on_an_intermittent_b1() -> None:
    """A B1/N alternation counts as a lasting B1: after warning_after tolerated B1 frames the
    paper spec raises the L1 warning, and keeps it while the alternation goes on."""
    spec = load_spec(shipped_spec_path("deepguard"))
    warnings = _alternate(Enforcer(compile_spec(spec)), 1000)
    first = warnings.index(True)
    assert first == 2 * spec.timing.warning_after  # the sixth B1 frame
    assert all(warnings[first:])


def test_a_spec_that_forgets_after_one_calm_frame_never_warns() -> None:
    """The counterpart: with the old reset (a calm frame forgets the tolerated anomalies, here
    written as an override) the same alternation self-heals for all 1,000 frames."""
    path = ROOT / "tests" / "fixtures" / "unsafe-specs" / "c4-v1-heal-forgets-after-one-calm.yaml"
    assert not any(_alternate(Enforcer(compile_spec(load_spec(path))), 1000))


def test_recover_after_1_no_longer_forgets_the_tolerated_anomalies() -> None:
    """The same alternation on a first level with ``recover_after: 1`` (before issue 19: healed
    for ever): the compiler keeps the count for 0.5 s of calm steps, so it warns too."""
    path = ROOT / "tests" / "fixtures" / "unusual-specs" / "u4-v1-recover-1-counts-flicker.yaml"
    spec = load_spec(path)
    assert spec.heal_forget() == 25  # max(recover_after 1, 0.5 s at 50 fps)
    warnings = _alternate(Enforcer(compile_spec(spec)), 1000)
    assert warnings.index(True) == 2 * spec.timing.warning_after
