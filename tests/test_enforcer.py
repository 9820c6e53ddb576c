"""The runtime enforcer: O' = O under nominal verdicts, monotone escalation, same-step braking,
fail-safe on bad input, and step-for-step agreement with the networkx graph."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, note
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, invariant, rule

from deepguard.enforcer import Automaton, Command, Enforcer, compile_spec
from deepguard.proofs.strategies import commands, guard_specs
from deepguard.specs import (
    GuardSpec,
    ResolvedBands,
    Verdict,
    load_spec,
    shipped_spec_path,
)

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
BRAKE = SPEC.actions["emergency_brake"]
B1, B3 = BANDS.cuts[0], BANDS.cuts[-1]

nominal_scores = st.floats(0.0, B1, exclude_max=True)
anomalous_scores = st.floats(B1, 1.0)
speeds = st.floats(0.0, 30.0)


def fresh() -> Enforcer:
    return Enforcer(AUTOMATON, bands=BANDS)


@given(st.lists(st.tuples(nominal_scores, commands(), speeds), min_size=1, max_size=200))
def test_output_equals_input_exactly_while_every_verdict_is_nominal(trace: list) -> None:
    enforcer = fresh()
    for score, command, speed in trace:
        decision = enforcer.step(score, command, speed)
        assert decision.command == command  # bit-for-bit: O' = O
        assert decision.state == "NOMINAL" and not decision.intervened
    assert len(enforcer.audit) == 0


@given(st.tuples(st.floats(-5, 5), st.floats(-5, 5), st.floats(-5, 5)))
def test_identity_passes_even_out_of_range_commands(command: tuple) -> None:
    assert fresh().step(0.0, command, 10.0).command == command


@given(
    st.lists(st.tuples(nominal_scores, commands(), speeds), max_size=30),
    st.lists(st.tuples(anomalous_scores, commands(), speeds), min_size=1, max_size=100),
)
def test_level_never_decreases_while_the_score_stays_above_the_first_band(
    prefix: list, anomaly: list
) -> None:
    enforcer = fresh()
    for score, command, speed in prefix:
        enforcer.step(score, command, speed)
    level = enforcer.level
    for score, command, speed in anomaly:
        decision = enforcer.step(score, command, speed)
        assert decision.level >= level
        level = decision.level


@given(st.lists(st.tuples(st.floats(0, 1), commands(), speeds), max_size=50), commands(), speeds)
def test_b3_brakes_in_the_same_step(prefix: list, command: tuple, speed: float) -> None:
    enforcer = fresh()
    for score, cmd, spd in prefix:
        enforcer.step(score, cmd, spd)
    decision = enforcer.step(B3 + 0.01, command, speed)
    assert decision.command.throttle == 0.0
    assert decision.command.brake >= BRAKE.min_brake


@given(st.lists(st.tuples(st.floats(0, 1), commands(), speeds), max_size=100))
def test_edits_only_restrict(trace: list) -> None:
    enforcer = fresh()
    for score, command, speed in trace:
        out = enforcer.step(score, command, speed).command
        assert out.steer == command[0]
        assert out.throttle <= command[1]
        assert out.brake >= command[2]


@pytest.mark.parametrize(
    "verdict",
    [
        math.nan,
        math.inf,
        None,
        "B9",
        17,
        object(),
        Verdict.faulted("camera unplugged"),
        Verdict(zone=99, score=0.1, error=0.1),
    ],
)
def test_bad_verdicts_fall_back_to_the_fail_safe_band_and_are_audited(verdict: object) -> None:
    enforcer = Enforcer(AUTOMATON, bands=BANDS)
    decision = enforcer.step(verdict, (0.0, 0.8, 0.0), 10.0)  # type: ignore[arg-type]
    assert decision.fault
    assert decision.state == "L3"  # fault_band: B3
    assert decision.command.throttle == 0.0
    assert enforcer.audit.records[-1] is decision
    assert "fault" in decision.reason


@pytest.mark.parametrize(
    "command", [(0.0, math.nan, 0.0), (math.inf, 0.2, 0.0), (0.1, 0.2), "gas", None]
)
def test_bad_commands_never_raise_and_brake(command: object) -> None:
    enforcer = fresh()
    decision = enforcer.step(0.0, command, 10.0)  # type: ignore[arg-type]
    assert decision.fault and decision.state == "L3"
    assert all(math.isfinite(x) for x in decision.command)
    assert decision.command.throttle == 0.0


def test_unknown_human_event_is_a_fault() -> None:
    decision = fresh().step(0.0, (0.0, 0.5, 0.0), 10.0, human="wave")
    assert decision.fault and "wave" in decision.reason


def test_paper_guard_sequence_heal_warn_slow_brake_handover_manual_reengage() -> None:
    enforcer = fresh()
    cmd = (0.0, 0.6, 0.0)
    steps = [enforcer.step(0.051, cmd, 10.0) for _ in range(5)]
    assert [d.state for d in steps] == [f"L1.heal{k}" for k in range(1, 6)]
    assert all(d.command == cmd and not d.warning for d in steps)  # self-healing: no edit
    d = enforcer.step(0.051, cmd, 10.0)
    assert d.state == "L1.r0" and d.warning and d.command == cmd  # persistent: warn
    d = enforcer.step(0.06, cmd, 10.0)
    assert d.level == 2 and d.command.throttle == SPEC.actions["speed_reduction"].max_throttle
    d = enforcer.step(0.07, cmd, 10.0)
    assert d.level == 3 and d.command == Command(0.0, 0.0, 0.8)
    d = enforcer.step(0.0, cmd, 5.0)  # the band drops but L3 is latched
    assert d.state == "L3"
    d = enforcer.step(0.0, cmd, 0.1)  # stopped: hand-over
    assert d.state == "DISENGAGED" and d.handover and d.mode == "disengaged"
    d = enforcer.step(0.0, cmd, 0.0, human="takeover")
    assert d.mode == "manual" and d.command == cmd
    d = enforcer.step(0.07, cmd, 5.0)  # the human drives through the anomaly
    assert d.mode == "manual" and d.command == cmd
    d = enforcer.step(0.0, cmd, 5.0, human="reengage")
    assert d.state == "NOMINAL"


def test_l1_recovers_after_recover_after_nominal_steps() -> None:
    enforcer = fresh()
    enforcer.step(0.056, (0, 0.5, 0), 10.0)  # B1+: no self-healing, warn at once
    assert enforcer.state == "L1.r0"
    states = [
        enforcer.step(0.01, (0, 0.5, 0), 10.0).state for _ in range(SPEC.timing.recover_after)
    ]
    assert states[-2] != "NOMINAL" and states[-1] == "NOMINAL"


def test_verdicts_band_names_and_indices_are_equivalent_to_scores() -> None:
    for score in (0.01, 0.052, 0.056, 0.06, 0.08):
        zone = BANDS.zone_of(score)
        by_score = fresh().step(score, (0, 1, 0), 9.0)
        by_verdict = fresh().step(Verdict(zone, score, score), (0, 1, 0), 9.0)
        by_name = fresh().step(BANDS.zones[zone], (0, 1, 0), 9.0)
        assert by_score.state == by_verdict.state == by_name.state


def test_reset_returns_to_nominal_and_keeps_the_audit() -> None:
    enforcer = fresh()
    enforcer.step(0.09, (0, 1, 0), 9.0)
    enforcer.reset()
    assert enforcer.state == "NOMINAL" and len(enforcer.audit) == 1


def test_audit_sink_writes_json_lines_after_an_open_header(tmp_path) -> None:
    import json

    from deepguard.enforcer import AuditLog

    path = tmp_path / "audit.jsonl"
    with path.open("w") as sink:
        enforcer = Enforcer(AUTOMATON, bands=BANDS, audit=AuditLog(sink))
        enforcer.step(0.07, (0.0, 0.9, 0.0), 5.0)
    header, record = (json.loads(line) for line in path.read_text().splitlines())
    assert header["kind"] == "open" and header["seq"] == 0
    assert record["seq"] == 1 and record["escalated"]
    assert record["state"] == "L3" and record["command"] == [0.0, 0.0, 0.8]


def _graph_step(automaton: Automaton, state: str, symbol: int) -> tuple[str, object]:
    """Interpret the networkx graph directly: follow the edge keyed by the symbol."""
    edges = [
        (dst, data["edit"])
        for _, dst, key, data in automaton.graph.out_edges(state, keys=True, data=True)
        if key == symbol
    ]
    assert len(edges) == 1
    return edges[0]


class RuntimeAgreesWithGraph(RuleBasedStateMachine):
    """Random specs, random verdict/command/speed/human traces: the flat-table runtime and a
    direct interpretation of the graph agree on every state and every output."""

    @initialize(spec=guard_specs())
    def compile(self, spec: GuardSpec) -> None:
        self.automaton = compile_spec(spec)
        zones = spec.signals["novelty"].zones
        cuts = tuple(float(i + 1) for i in range(len(zones) - 1))
        self.bands = ResolvedBands(cuts=cuts, zones=zones)
        self.enforcer = Enforcer(self.automaton, bands=self.bands)
        self.state = self.automaton.initial
        self.stop_speed = spec.vehicle.stop_speed

    @rule(
        score=st.floats(0, 6) | st.just(math.nan),
        command=commands(),
        speed=st.floats(0, 20),
        human=st.sampled_from(["none", "none", "none", "takeover", "reengage"]),
    )
    def step(self, score: float, command: tuple, speed: float, human: str) -> None:
        decision = self.enforcer.step(score, command, speed, human)
        fault = math.isnan(score)
        zone = 0 if fault else self.bands.zone_of(score)
        speed_zone = 0 if speed <= self.stop_speed else 1
        symbol = self.automaton.alphabet.index(((zone,), (fault,), speed_zone, human))
        dst, edit = _graph_step(self.automaton, self.state, symbol)
        note(f"{self.state} --{self.automaton.describe_symbol(symbol)}--> {dst}")
        assert decision.state == dst
        assert decision.edit == edit
        assert decision.command == edit.apply(Command(*command))
        self.state = dst

    @invariant()
    def same_state(self) -> None:
        if hasattr(self, "enforcer"):
            assert self.enforcer.state == self.state


TestRuntimeAgreesWithGraph = RuntimeAgreesWithGraph.TestCase
