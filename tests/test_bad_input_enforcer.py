"""Bad-input table (docs/bad-input.md), enforcer rows without a test elsewhere: a long run of
hostile steps never raises, only restricts a valid O, and keeps the audit log bounded."""

from __future__ import annotations

import json
import math
import random
from fractions import Fraction
from pathlib import Path

from deepguard.enforcer import AuditLog, Enforcer, compile_spec
from deepguard.enforcer.audit import DEFAULT_KEEP, MAX_REASON_CHARS
from deepguard.enforcer.runtime import FAIL_SAFE_COMMAND
from deepguard.specs import Verdict, load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
STEPS = 200_000


class RaisingFloat:
    def __float__(self) -> float:
        raise RuntimeError("sensor bus down")


# (value, usable?) pools: what a buggy or hostile control loop can send
VERDICTS = [
    (0.01, True), (0.052, True), (0.06, True), (0.09, True), (3, True), ("B2", True),
    (Verdict(zone=1, score=0.05, error=0.05), True), (Fraction(1, 100), True),
    (math.nan, False), (-math.inf, False), (None, False), (True, False), ("B9", False),
    (10**400, False), (-1, False), ([0.01], False), (RaisingFloat(), False),
    (Verdict.faulted("camera dead " * 1000), False),
]  # fmt: skip
COMMANDS = [
    ((0.0, 0.9, 0.0), True), ([0.3, 0.5, 0.1], True), ((-1, 1, 0), True), ((0.2, 5.0, -3.0), True),
    ((0.0, math.nan, 0.0), False), ((0.0, 10**400, 0.0), False), ("gas", False), (None, False),
    ((0.0, 0.5), False), ((0.0, True, 0.0), False), ({1.0, 2.0, 3.0}, False),
    ((0.0, RaisingFloat(), 0.0), False), (list(range(10_000)), False),
]  # fmt: skip
SPEEDS = [
    (0.0, True), (0.3, True), (12.0, True), (10**300, True),
    (math.nan, False), (math.inf, False), (-0.5, False), (None, False), ("3", False),
    (RaisingFloat(), False),
]  # fmt: skip
HUMANS = [
    ("none", True), ("takeover", True), ("reengage", True),
    ("wave", False), (None, False), (["takeover"], False), ({"a": 1}, False),
]  # fmt: skip


def _hostile_run(enforcer: Enforcer, steps: int, seed: int) -> tuple[int, int]:
    """``steps`` random steps from the pools, each checked; returns (faults, longest reason)."""
    rng = random.Random(seed)
    faults, longest_reason = 0, 0
    for _ in range(steps):
        (verdict, v_ok), (command, c_ok) = rng.choice(VERDICTS), rng.choice(COMMANDS)
        (speed, s_ok), (human, h_ok) = rng.choice(SPEEDS), rng.choice(HUMANS)
        decision = enforcer.step(verdict, command, speed, human)
        out = decision.command
        if c_ok:
            assert out.steer == float(command[0])
            assert out.throttle <= float(command[1]) and out.brake >= float(command[2])
        else:
            assert out == FAIL_SAFE_COMMAND
        assert decision.fault is not (v_ok and c_ok and s_ok and h_ok)
        faults += decision.fault
        longest_reason = max(longest_reason, len(decision.reason))
    return faults, longest_reason


def test_two_hundred_thousand_hostile_steps_never_raise_and_only_restrict() -> None:
    enforcer = Enforcer(AUTOMATON, bands=BANDS)
    faults, longest_reason = _hostile_run(enforcer, STEPS, seed=10)
    assert faults > STEPS // 2
    assert longest_reason < 1000  # a 12,000-character fault reason or a 10,000-item command
    # memory stays bounded over the whole run; the counters cover every record
    assert len(enforcer.audit.records) == DEFAULT_KEEP
    assert enforcer.audit.fault_count == faults


def test_a_hostile_run_keeps_the_audit_file_bounded_and_gapless(tmp_path: Path) -> None:
    log = tmp_path / "audit.jsonl"
    audit = AuditLog.open(log, max_bytes=200_000, backups=1, fsync="never")
    faults, _ = _hostile_run(Enforcer(AUTOMATON, bands=BANDS, audit=audit), 20_000, seed=11)
    audit.close()
    assert audit.sink_failures == 0 and audit.fault_count == faults
    assert sorted(p.name for p in tmp_path.iterdir()) == ["audit.jsonl", "audit.jsonl.1"]
    assert all(p.stat().st_size <= 200_000 for p in tmp_path.iterdir())
    lines = [*Path(f"{log}.1").read_text().splitlines(), *log.read_text().splitlines()]
    records = [json.loads(line) for line in lines]
    seqs = [r["seq"] for r in records if r.get("kind") != "open"]
    assert seqs == list(range(seqs[0], audit.last_seq + 1))  # no gap across the rotation
    assert max(len(r.get("reason", "")) for r in records) <= MAX_REASON_CHARS
