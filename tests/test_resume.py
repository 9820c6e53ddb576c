"""Resuming the ADS (issue 22, item 3): the ``resume:`` rule of the spec language, its states
in the automaton and the runtime, the C backend deciding it as Python does, specs without the
rule compiling to the same automata as before, and the testbed's human following it (the
proofs: tests/test_resume_proofs.py)."""

from __future__ import annotations

import random
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.enforcer import Automaton, Enforcer, compile_spec, native
from deepguard.enforcer.export import export
from deepguard.proofs.promela import promela_model
from deepguard.specs import SpecError, load_spec, parse_spec, shipped_spec_path
from deepguard.testbed.handover import HandoverProtocol, resume_ready

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "specs" / "v2-resume.yaml"
TEXT = EXAMPLE.read_text()
RESUME_PROPERTIES = ("resume_evidence", "resume_capped", "resume_restops")
CMD = (0.1, 0.8, 0.0)

#: the automaton sha256 (first 40 hex digits) of every shipped and example spec, measured on
#: the commit before the resume rule: a spec without ``resume:`` compiles to the same automaton
PINNED = {
    "examples/specs/broken-b2-stays-in-l1.yaml": "7d9be31cab8be2299e8f5575dbba4cc9babe16ef",
    "examples/specs/broken-brakes-only-slow.yaml": "e68c6f4f99ac1405a86b00efab8798f59e32342a",
    "examples/specs/broken-cut-beyond-limit.yaml": "b770fcd912fb0cc575ad42a6cd366f8a55fb7607",
    "examples/specs/broken-early-recovery.yaml": "90eb2a9fbd4198b6b00a7e2e1bbdfaabb6139e89",
    "examples/specs/broken-fault-as-nominal.yaml": "c0518727193c7c96ade46be26c951f3c122374a2",
    "examples/specs/broken-fault-below-top.yaml": "d3e44105f74fc76699ff26422d4bf5db3b2c41d3",
    "examples/specs/broken-fault-only-level.yaml": "e3e79eb97be29e04568e59cf22a4e3f04787a9bf",
    "examples/specs/broken-handover-without-brake.yaml": "3789a2890ac43b7826ae51a68cfd40ba7d9570b8",
    "examples/specs/broken-heal-forgets.yaml": "3f70fb961114bdd80bfda9fac225f1f527f32761",
    "examples/specs/broken-heals-forever.yaml": "cd8a609e92fc751e99787cc7446ba1176c385598",
    "examples/specs/broken-ignores-takeover.yaml": "5bc546cb358a3c41bdebf823f47eaa4966fb475a",
    "examples/specs/broken-keeps-throttle.yaml": "a9a05cd72b6648da6c6274242983f8d65cf6830b",
    "examples/specs/broken-manual-without-takeover.yaml": "c417b5a276a1fb2f5950164a884830",
    "examples/specs/broken-never-hands-over.yaml": "e0b492cfb9aca28e0414aa94dcfff2b4186041b4",
    "examples/specs/broken-reengage-cancels-latch.yaml": "b72ff80925fc95afcebf8afa32917850ca80cad5",
    "examples/specs/broken-unread-signal.yaml": "5548b376bfd5edf2170df7fd033fbd3de580dbde",
    "examples/specs/broken-v2-speed-alone.yaml": "d036f4e583b7975ed12a54a18189fa229fb93e55",
    "examples/specs/v2-speed-dependent.yaml": "c95d115f8ed2cacae832b74e9d9a3dde2d567a63",
    "examples/specs/v2-three-signals.yaml": "79d7589f2b504f87011bde0c8fcc8f6b154925b9",
    "examples/specs/v2-two-signals.yaml": "027b2b0ce780370044c774ca8ade99951f5d582f",
    "specs/deepguard-aware.yaml": "370f15f5ea2b5903a8deed5a6d45bddb236b0a78",
    "specs/deepguard-calibrated.yaml": "bde85693f1e4ba16eab93295de42338aa4c4094c",
    "specs/deepguard.yaml": "28aa2e2465a73f4950c8a5aaf9078da646306a89",
}


@pytest.fixture(scope="module")
def automaton() -> Automaton:
    return compile_spec(load_spec(EXAMPLE))


# -- the spec language ------------------------------------------------------------------------
def test_the_rule_loads_with_its_defaults_and_counts_its_states(automaton: Automaton) -> None:
    spec = automaton.spec
    assert spec.resume is not None and spec.resume.after == 50 and spec.resume.calm == ("cte",)
    assert spec.speed_cuts == (0.5, 10.0, 12.0, 16.0)  # the cap's target is a speed cut
    assert spec.cells() == (len(automaton.states), len(automaton.alphabet)) == (153, 300)
    names = [s.name for s in automaton.states]
    assert "MANUAL.c49" in names and "MANUAL.c50" not in names
    assert [n for n in names if ".resumed" in n] == [f"slow.resumed.r{k}" for k in range(25)]
    default = load_spec(TEXT.replace("  calm: [cte]", ""))
    assert default.resume is not None and default.resume.calm is None
    assert compile_spec(default).sha256() == automaton.sha256()  # every decisive signal: cte


@pytest.mark.parametrize(
    ("change", "where"),
    [
        (("after: 50 ", "after: 0 "), "resume.after"),
        (("after: 50 ", "after: 2001 "), "resume.after"),
        (("after: 50 ", "after: true "), "resume.after"),
        (("calm: [cte]", "calm: [drift]"), "resume.calm.0"),
        (("calm: [cte]", "calm: [cte, cte]"), "resume.calm.1"),
        (("calm: [cte]", "calm: []"), "resume.calm"),
        (("target: 10.0", "target: 0.2"), "resume.speed_cap.target"),
        (("target: 10.0", "target: .inf"), "resume.speed_cap.target"),
        (("  calm: [cte]", "  every: 3\n  calm: [cte]"), "resume.every"),
    ],
)
def test_a_bad_rule_is_refused_naming_its_field_and_line(change: tuple, where: str) -> None:
    text = TEXT.replace(*change)
    assert text != TEXT
    with pytest.raises(SpecError) as err:
        parse_spec(text, source="r.yaml")
    found = [(".".join(map(str, e.loc)), e.line) for e in err.value.errors]
    line = next(i for i, row in enumerate(text.splitlines(), 1) if row.startswith("resume:"))
    assert any(loc == where and line < (n or 0) <= line + 4 for loc, n in found), found


def test_the_rule_needs_a_cap_and_a_level_below_the_top() -> None:
    with pytest.raises(SpecError, match="speed_cap"):
        parse_spec(TEXT.replace("  speed_cap: {target: 10.0, brake: 0.2, hold_throttle: 0.3}", ""))
    one = TEXT.split("levels:")[0] + (
        "levels:\n  - name: stop\n    trigger: 'cte >= B3'\n    protects: [SR1, SR2]\n"
        "    actions: [emergency_brake, safe_disengagement]\n"
        "resume: {after: 50, speed_cap: {target: 10.0}}\n"
    )
    with pytest.raises(SpecError, match="at least two levels"):
        parse_spec(one)


@pytest.mark.parametrize(
    "names",
    [
        [n for n in PINNED if n.startswith("specs/")],
        pytest.param([n for n in PINNED if n.startswith("examples/")], marks=pytest.mark.slow),
    ],
    ids=["shipped", "examples"],
)
def test_specs_without_the_rule_compile_to_the_automata_of_before(names: list[str]) -> None:
    for name in names:
        sha256 = PINNED[name]
        spec = load_spec(ROOT / name)
        assert spec.resume is None and "resume" not in spec.canonical_json()
        assert compile_spec(spec).sha256().startswith(sha256), name
    aware = load_spec(shipped_spec_path("deepguard-aware"))
    spelled = load_spec(shipped_spec_path("deepguard-aware").read_text() + "resume: null\n")
    assert spelled.sha256() == aware.sha256()


# -- the automaton and the runtime --------------------------------------------------------------
def test_after_a_stop_the_ads_resumes_on_calm_drift_under_the_cap(automaton: Automaton) -> None:
    e = Enforcer(automaton)
    fog = {"novelty": "B2", "cte": "N"}
    assert e.step({"novelty": "B2", "cte": "B2"}, CMD, 20.0).state == "stop"
    assert e.step(fog, CMD, 0.2).state == "DISENGAGED"
    assert e.step(fog, CMD, 0.2, "reengage").state == "DISENGAGED"  # a re-engage alone: no
    assert e.step(fog, CMD, 0.2, "takeover").state == "MANUAL"
    states = [e.step(fog, CMD, 6.0).state for _ in range(48)]
    assert states[0] == "MANUAL.c1" and states[-1] == "MANUAL.c48"
    assert e.step(fog, CMD, 6.0, "reengage").state == "MANUAL.c49"  # 49 steps: one short
    d = e.step(fog, CMD, 6.0, "reengage")
    assert (d.state, d.mode, d.level) == ("slow.resumed.r0", "auto", 3)
    assert d.reason.endswith("(resume)") and d.command.throttle == 0.3  # the cap's hold
    d = e.step(fog, CMD, 11.0)  # above the cap: throttle 0, the cap's brake
    assert (d.command.throttle, d.command.brake) == (0.0, 0.2)
    d = e.step({"novelty": "B2", "cte": "B3"}, CMD, 9.0)  # a decisive top band: stop again
    assert (d.state, d.command.throttle, d.command.brake) == ("stop", 0.0, 0.8)


def test_evidence_is_consecutive_and_the_cap_lasts_until_all_is_nominal(
    automaton: Automaton,
) -> None:
    e = Enforcer(automaton)
    e.step({"novelty": "N", "cte": "N"}, CMD, 5.0, "takeover")
    for _ in range(30):
        e.step({"novelty": "B1", "cte": "N"}, CMD, 5.0)
    assert e.step({"novelty": "N", "cte": "B1"}, CMD, 5.0).state == "MANUAL"  # drift: restart
    assert e.step({"novelty": "N", "cte": "fault"}, CMD, 5.0).state == "MANUAL"
    for _ in range(50):
        e.step({"novelty": "B1", "cte": "N"}, CMD, 5.0, "reengage")
    assert e.state == "slow.resumed.r0"
    assert [e.step({"novelty": "N", "cte": "N"}, CMD, 5.0).state for _ in range(3)][-1] == (
        "slow.resumed.r3"
    )
    assert e.step({"novelty": "B1", "cte": "N"}, CMD, 5.0).state == "slow.resumed.r0"
    assert [e.step({"novelty": "N", "cte": "N"}, CMD, 5.0).state for _ in range(25)][-1] == (
        "NOMINAL"
    )


def test_every_export_carries_the_resume_states(automaton: Automaton) -> None:
    from deepguard.enforcer.codegen_c import generate_c

    for fmt in ("dot", "json", "mermaid"):
        text = export(automaton, fmt)
        assert "MANUAL.c49" in text and "slow.resumed.r0" in text, fmt
    header, source = generate_c(automaton)
    assert '"slow.resumed.r0"' in header + source
    model = promela_model(automaton)
    assert "resume_evidence" in model.claims and "#define RESUME_AFTER 50" in model.text


def _resume_trace(a: Automaton, steps: int, seed: int) -> list[tuple[Any, ...]]:
    """Steps biased to walk through stops, MANUAL, runs of evidence, resumes and resumed
    driving: blocks of hostile random steps, and blocks of a takeover, 40-60 steps of evidence
    (cte N, novelty any band) and re-engages at their end."""
    rng = random.Random(seed)
    trace: list[tuple[Any, ...]] = []
    speeds = (0.0, 0.3, 5.0, 9.9, 10.0, 11.0, 13.0, 20.0, float("nan"))
    commands = (CMD, (0.0, 1.0, 0.0), (0.2, 0.3, 0.4), (0.0, float("inf"), 0.0))
    while len(trace) < steps:
        if rng.random() < 0.5:  # a hand-back: takeover, evidence, re-engage
            trace.append(({"novelty": "B2", "cte": "N"}, CMD, 3.0, "takeover"))
            for k in range(rng.randint(40, 60)):
                novelty = rng.choice(("N", "B1", "B2"))
                human = "reengage" if k > 44 and rng.random() < 0.7 else "none"
                trace.append(
                    (
                        {"novelty": novelty, "cte": "N"},
                        rng.choice(commands[:3]),  # finite: no whole-step fault
                        rng.choice(speeds[:-1]),
                        human,
                    )
                )
        for _ in range(rng.randint(5, 60)):  # driving, resumed or not: anything goes
            cte = "N" if rng.random() < 0.85 else rng.choice(("B1", "B2", "B3", float("nan")))
            verdicts: dict[str, Any] = {"novelty": rng.choice(("N", "B1", "B2", 2)), "cte": cte}
            if rng.random() < 0.02:
                verdicts.pop("novelty")
            human = rng.choices(("none", "takeover", "reengage", "wave"), (90, 2, 6, 2))[0]
            trace.append((verdicts, rng.choice(commands), rng.choice(speeds), human))
    return trace[:steps]


@pytest.mark.filterwarnings("ignore::deepguard.specs.DeepGuardWarning")  # NaN scores: faults
@pytest.mark.skipif(native.native_available() is not None, reason="no C compiler")
def test_the_c_backend_resumes_exactly_as_python(automaton: Automaton) -> None:
    python, c = Enforcer(automaton), Enforcer(automaton, backend="c")
    seen = set()
    for args in _resume_trace(automaton, 20_000, seed=22):
        want, got = python.step(*args), c.step(*args)
        assert got == want, args
        seen.add(want.state.rsplit(".r", 1)[0] if ".resumed" in want.state else want.state[:8])
    assert {"slow.resumed", "MANUAL.c", "stop", "DISENGAG"} <= seen
    assert list(c.audit.records) == list(python.audit.records)


@pytest.mark.filterwarnings("ignore::deepguard.specs.DeepGuardWarning")
@pytest.mark.skipif(native.native_available() is not None, reason="no C compiler")
def test_the_ctypes_c_step_resumes_exactly_as_python(automaton: Automaton) -> None:
    from deepguard.enforcer.cbackend import CEnforcer

    python, c = Enforcer(automaton), CEnforcer(automaton)
    for args in _resume_trace(automaton, 5_000, seed=7):
        want, got = python.step(*args), c.step(*args)
        assert (got.state, got.command, got.fault) == (want.state, want.command, want.fault), args


# -- the testbed's human ------------------------------------------------------------------------
def _closed_loop(spec_text: str, steps: int) -> list[str]:
    """A persisting fog (novelty B2 throughout) and a drift that stops the car once; the human
    takes over 25 steps after the request, drives back to the centre (cte N), and gives back
    as the protocol says. A toy speed model: braking slows the car, the ADS speeds it up."""
    automaton = compile_spec(load_spec(spec_text))
    enforcer, human = Enforcer(automaton), HandoverProtocol(human_delay=25, reengage_after=150)
    speed, event, modes = 14.0, "none", []
    for step in range(steps):
        cte = "B2" if 20 <= step < 25 else "N"
        d = enforcer.step({"novelty": "B2", "cte": cte}, CMD, speed, event)
        speed = max(0.0, speed - 8 * d.command.brake / 50 + 4 * d.command.throttle / 50)
        nominal = not d.fault and d.band.endswith("=N") and "=B" not in d.band
        event = human.update(d.mode, d.handover, nominal, resume_ready(d.state, automaton))
        modes.append(d.state if d.mode == "auto" and ".resumed" in d.state else d.mode)
    return modes


def test_the_testbed_human_gives_control_back_under_a_persisting_anomaly() -> None:
    with_rule = _closed_loop(TEXT, 600)
    without = _closed_loop(shipped_spec_path("deepguard-aware").read_text(), 600)
    assert "disengaged" in with_rule and "manual" in with_rule
    assert "manual" in without and without[-1] == "manual"  # stays stopped for ever
    resumed = with_rule.index("slow.resumed.r0")
    assert with_rule.index("manual") + 150 <= resumed <= with_rule.index("manual") + 151
    assert all(m not in ("manual", "disengaged") for m in with_rule[resumed:])


@given(
    after=st.integers(1, 8),
    seq=st.lists(st.tuples(st.sampled_from(("auto", "manual")), st.booleans()), max_size=60),
)
def test_under_a_rule_the_human_offers_the_reengage_whenever_the_guard_is_ready(
    after: int, seq: list[tuple[str, bool]]
) -> None:
    protocol, driven = HandoverProtocol(human_delay=0, reengage_after=after), 0
    for mode, ready in seq:
        driven = driven + 1 if mode == "manual" else 0
        event = protocol.update(mode, False, nominal=False, ready=ready and mode == "manual")
        assert (event == "reengage") == (mode == "manual" and driven >= after and ready)


def _drive(spec_path: Path, steps: int) -> list[str]:
    """A run of the testbed's closed loop (simulator, an untrained DAVE-2, the loop's human)
    under a guard of ``spec_path`` whose camera novelty is held at B2 (a persisting anomaly)
    and whose drift is |cte| from the vehicle reading; the driving mode of every step."""
    import csv
    import tempfile

    from deepguard.enforcer import Guard, OnReading
    from deepguard.specs import ResolvedBands
    from deepguard.testbed.loop import DriveConfig, drive
    from deepguard.testbed.models import ADSDriver, build_model

    class Fog:
        def reset(self) -> None: ...

        def step(self, frame: Any) -> str:
            return "B2"

    class Drift:
        def reset(self) -> None: ...

        def step(self, reading: Any) -> float:
            return abs(float(reading.cte))

    automaton = compile_spec(load_spec(spec_path))
    bands = {"cte": ResolvedBands(cuts=(1.0, 1.6, 2.0), zones=("N", "B1", "B2", "B3"))}
    guard = Guard({"novelty": Fog(), "cte": OnReading(Drift())}, Enforcer(automaton, bands))
    with tempfile.TemporaryDirectory() as tmp:
        log = Path(tmp) / "run.csv"
        config = DriveConfig(steps=steps, track=1001, guarded=True)
        drive(config, driver=ADSDriver(build_model("dave2"), "dave2"), guard=guard, log=log)
        rows = list(csv.DictReader(log.open()))
    return [r["mode"] + ("/resumed" if ".resumed" in r["state"] else "") for r in rows]


@pytest.mark.slow
def test_in_the_closed_loop_a_resume_guard_gives_control_back_under_persisting_fog() -> None:
    resumed = _drive(EXAMPLE, 600)
    stuck = _drive(shipped_spec_path("deepguard-aware"), 600)
    assert "manual" in resumed and "auto/resumed" in resumed[resumed.index("manual") :]
    assert "manual" in stuck and set(stuck[stuck.index("manual") :]) == {"manual"}
