"""The audit log: durable JSON lines (flushed per record, fsync per policy), sequence numbers
and timestamps, rotation, a bounded memory, bounded reasons, failures surfaced, and
``deepguard log summarize``."""

from __future__ import annotations

import io
import json
import math
import os
import time
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

from deepguard.enforcer import AuditLog, Enforcer, compile_spec
from deepguard.enforcer.audit import MAX_REASON_CHARS, JsonlSink
from deepguard.enforcer.cli import main as cli_main
from deepguard.enforcer.logsummary import audit_files, summarize_audit
from deepguard.specs import load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
CMD = (0.0, 0.6, 0.0)


def lines(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def guarded(log: AuditLog) -> Enforcer:
    return Enforcer(AUTOMATON, bands=BANDS, audit=log)


def paper_run(enforcer: Enforcer) -> None:
    """Escalate to L3, stop, hand over, take over, re-engage; one fault on the way."""
    for score in (0.051,) * 6 + (0.06, 0.07):
        enforcer.step(score, CMD, 10.0)
    enforcer.step(math.nan, CMD, 5.0)
    enforcer.step(0.0, CMD, 5.0)
    enforcer.step(0.0, CMD, 0.05)
    enforcer.step(0.0, CMD, 0.0, human="takeover")
    enforcer.step(0.0, CMD, 5.0, human="reengage")


def test_each_record_is_in_the_file_when_append_returns(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    log = AuditLog.open(path)
    enforcer = guarded(log)
    for k in range(1, 4):
        enforcer.step(0.09, CMD, 10.0)
        assert lines(path)[-1]["seq"] == k  # read by another handle, the file still open
    log.close()


def test_records_carry_seq_and_both_clocks_in_order(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    with AuditLog.open(path) as log:
        paper_run(guarded(log))
    header, *records = lines(path)
    assert header["kind"] == "open" and header["seq"] == 0 and header["pid"] == os.getpid()
    assert [r["seq"] for r in records] == list(range(1, len(records) + 1))
    assert all(r["kind"] == "decision" for r in records)
    walls = [r["wall_time"] for r in records]
    monos = [r["monotonic"] for r in records]
    assert monos == sorted(monos) and walls[0] >= header["wall_time"]
    assert sum(r["escalated"] for r in records) == log.escalation_count >= 3


@pytest.mark.parametrize(("policy", "expected"), [("every", None), ("events", 5), ("never", 0)])
def test_fsync_policy(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, policy: str, expected: int | None
) -> None:
    calls: list[int] = []
    real = os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append(fd), real(fd)))
    sink = JsonlSink(tmp_path / "a.jsonl")
    log = AuditLog(sink, fsync=policy)  # type: ignore[arg-type]
    paper_run(guarded(log))
    header = 0 if policy == "never" else 1
    n = len(calls) - header
    if policy == "every":
        assert n == log.last_seq
    else:
        # events: L1 (B1), L2, L3 escalations, the fault onset, the hand-over request
        assert n == expected
    assert log.escalation_count == 3 and log.handover_count == 1 and log.fault_count == 1


def test_a_sustained_fault_is_forced_to_disk_once_not_every_step(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    calls: list[int] = []
    monkeypatch.setattr(os, "fsync", lambda fd: calls.append(fd))
    log = AuditLog(JsonlSink(tmp_path / "a.jsonl"))
    enforcer = guarded(log)
    for _ in range(50):
        enforcer.step(None, CMD, 10.0)  # a dead monitor
    assert log.fault_count == 50
    assert len(calls) == 2  # the header, then the fault onset (also the escalation to L3) once
    assert len(lines(tmp_path / "a.jsonl")) == 51  # but every record is written


def test_rotation_keeps_backups_and_an_unbroken_sequence(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    with AuditLog.open(path, max_bytes=4000, backups=50) as log:
        enforcer = guarded(log)
        for _ in range(60):
            enforcer.step(0.09, CMD, 10.0)
    files = audit_files(path, backups=True)
    assert len(files) > 3
    assert all(f.stat().st_size <= 4000 for f in files)
    seqs = [r["seq"] for f in files for r in lines(f)]
    assert seqs == list(range(0, 61))
    summary = summarize_audit(files)
    assert summary["gaps"] == [] and summary["decisions"] == 60


def test_rotation_drops_the_oldest_beyond_backups(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    with AuditLog.open(path, max_bytes=2000, backups=2) as log:
        enforcer = guarded(log)
        for _ in range(80):
            enforcer.step(0.09, CMD, 10.0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.jsonl", "a.jsonl.1", "a.jsonl.2"]
    assert lines(path)[-1]["seq"] == 80
    summary = summarize_audit(audit_files(path, backups=True))
    assert summary["gaps"] == []  # the kept files start mid-session: not a gap


@given(st.integers(0, 30), st.integers(1, 200))
def test_memory_keeps_the_most_recent_records_and_counts_all(keep: int, steps: int) -> None:
    log = AuditLog(keep=keep)
    enforcer = guarded(log)
    decisions = [enforcer.step(0.09 if i % 2 else None, CMD, 10.0) for i in range(steps)]
    assert list(log.records) == decisions[-keep:] if keep else len(log) == 0
    assert log.last_seq == steps and log.fault_count == (steps + 1) // 2
    assert log.counters()["records"] == steps


def test_the_default_memory_is_bounded() -> None:
    log = AuditLog()
    enforcer = guarded(log)
    for _ in range(25_000):
        enforcer.step(0.09, CMD, 10.0)
    assert len(log) == 10_000 and log.last_seq == 25_000


def test_reasons_are_bounded_in_memory_and_in_the_file(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    with AuditLog.open(path) as log:
        decision = guarded(log).step(0.0, [0.0] * 200_000, 10.0)
    assert len(decision.reason) < 600
    assert len(lines(path)[-1]["reason"]) <= MAX_REASON_CHARS
    assert path.stat().st_size < 5000  # not a 1 MB line


def test_a_text_stream_sink_works_without_a_file_descriptor() -> None:
    stream = io.StringIO()
    log = AuditLog(stream, fsync="every")
    guarded(log).step(0.09, CMD, 10.0)
    assert log.sink_failures == 0
    assert [json.loads(x)["seq"] for x in stream.getvalue().splitlines()] == [0, 1]


def test_a_torn_line_left_by_a_crash_stays_apart_from_new_records(tmp_path: Path) -> None:
    path = tmp_path / "a.jsonl"
    path.write_text('{"kind": "open", "seq": 0}\n{"kind": "decision", "seq": 1}\n{"kind": "dec')
    with AuditLog.open(path) as log:
        guarded(log).step(0.09, CMD, 10.0)
    summary = summarize_audit([path])
    assert summary["torn_lines"] == [{"file": "a.jsonl", "line": 3, "final": True}]
    assert summary["sessions"] == 2 and summary["gaps"] == []
    assert cli_main(["log", "summarize", str(path)]) == 0  # a crash artifact is not damage


class FlakySink:
    """Fails on the writes whose index is in ``failing``."""

    def __init__(self, failing: set[int]) -> None:
        self.failing, self.n, self.text = failing, 0, []

    def write(self, line: str) -> None:
        self.n += 1
        if self.n in self.failing:
            raise OSError(5, "Input/output error")
        self.text.append(line)

    def flush(self) -> None:
        pass


def test_a_lost_record_shows_as_a_gap(tmp_path: Path) -> None:
    sink = FlakySink({3, 4})  # write 1 is the header: seq 2 and 3 fail
    log = AuditLog(sink)  # type: ignore[arg-type]
    enforcer = guarded(log)
    for _ in range(5):
        enforcer.step(0.09, CMD, 10.0)
    assert log.sink_failures == 2 and len(log) == 5
    path = tmp_path / "a.jsonl"
    path.write_text("".join(sink.text))
    summary = summarize_audit([path])
    assert summary["gaps"] == [{"session": 1, "missing_from": 2, "missing_to": 3}]
    assert cli_main(["log", "summarize", str(path)]) == 1


def test_log_summarize_prints_a_runs_interventions(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "a.jsonl"
    with AuditLog.open(path) as log:
        paper_run(guarded(log))
    assert cli_main(["log", "summarize", str(path)]) == 0
    text = capsys.readouterr().out
    assert f"{log.last_seq} decisions in 1 session(s)" in text
    assert "escalations: 3" in text and "hand-over requests: 1" in text
    assert "sequence gaps: 0" in text and "L3" in text
    assert cli_main(["log", "summarize", "--json", str(path)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["faults"] == 1 and summary["by_state"]["L3"] >= 3
    assert summary["escalations"]["first"]["state"] == "L1.heal1"
    assert summary["escalations"]["last"]["level"] == 3


def test_log_summarize_of_a_missing_file_is_a_one_line_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert cli_main(["log", "summarize", str(tmp_path / "none.jsonl")]) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_bad_options_are_refused() -> None:
    with pytest.raises(ValueError, match="fsync"):
        AuditLog(fsync="sometimes")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="max_bytes"):
        JsonlSink("/tmp/never-created.jsonl", max_bytes=0)


def test_a_write_that_fails_halfway_does_not_glue_the_next_record_to_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "a.jsonl"
    log = AuditLog.open(path)
    enforcer = guarded(log)
    enforcer.step(0.09, CMD, 10.0)
    real_write, calls = os.write, []

    def half_then_fail(fd: int, data: bytes) -> int:
        calls.append(len(data))
        if len(calls) == 1:
            return real_write(fd, bytes(data[: len(data) // 2]))
        if len(calls) == 2:
            raise OSError(28, "No space left on device")
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", half_then_fail)
    enforcer.step(0.09, CMD, 10.0)  # seq 2: half written, then the disk is full
    enforcer.step(0.09, CMD, 10.0)  # seq 3: written whole, on a line of its own
    log.close()
    assert log.sink_failures == 1
    summary = summarize_audit([path])
    assert summary["decisions"] == 2 and summary["gaps"][0]["missing_from"] == 2
    assert summary["torn_lines"] == [{"file": "a.jsonl", "line": 3, "final": False}]
    assert lines_ok(path)[-1]["seq"] == 3


def lines_ok(path: Path) -> list[dict]:
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except ValueError:
            continue
    return out


def test_bench_refuses_an_unwritable_json_path_before_any_work(
    tmp_path: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    """``deepguard bench`` (the enforcer CLI's other command) checks ``--json`` first."""
    for target, why in ((tmp_path / "none" / "r.json", "No such file"), (tmp_path, "directory")):
        started = time.monotonic()
        assert cli_main(["bench", "--quick", "--json", str(target)]) == 2
        assert time.monotonic() - started < 30  # refused at once, not after the benchmark
        err = capfd.readouterr().err
        assert err.count("\n") == 1 and f"cannot write --json {target}: " in err and why in err
    assert list(tmp_path.iterdir()) == []  # the check leaves nothing behind
