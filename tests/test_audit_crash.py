"""The audit log survives a crash: a guarded loop killed with SIGKILL loses no record it
acknowledged, leaves no gap in the sequence, and at most a torn last line that no
acknowledgement covers."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from deepguard.enforcer import AuditLog

CHILD = """
import sys
from deepguard.enforcer import AuditLog, Enforcer, compile_spec
from deepguard.specs import load_spec, shipped_spec_path

spec = load_spec(shipped_spec_path())
log = AuditLog.open(sys.argv[1], fsync="events", max_bytes=int(sys.argv[2]) or None, backups=1000)
enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve(), audit=log)
scores = (0.051, 0.051, 0.06, 0.09, float("nan"), 0.0, 0.07, 0.0)
out, last, i = sys.stdout, 0, 0
while True:  # runs until killed; every step is audited, escalations and faults included
    enforcer.step(scores[i % 8], (0.0, 0.5, 0.0), 0.0 if i % 97 == 0 else 6.0)
    if log.last_seq != last:
        last = log.last_seq
        out.write(f"{last}\\n")  # the acknowledgement: append returned this seq
        out.flush()
    i += 1
"""


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
@pytest.mark.parametrize(("acks_before_kill", "max_bytes"), [(300, 0), (3000, 0), (2000, 20_000)])
def test_sigkill_loses_no_acknowledged_record(
    tmp_path: Path, acks_before_kill: int, max_bytes: int
) -> None:
    path = tmp_path / "audit.jsonl"
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, str(path), str(max_bytes)],
        stdout=subprocess.PIPE,
        text=True,
    )
    acked: list[int] = []
    deadline = time.monotonic() + 30
    assert child.stdout is not None
    while len(acked) < acks_before_kill and time.monotonic() < deadline:
        line = child.stdout.readline()
        if not line:
            break
        acked.append(int(line))
    os.kill(child.pid, signal.SIGKILL)  # mid-run, by its pid
    rest, _ = child.communicate(timeout=10)
    acked += [int(x) for x in rest.split()]  # acknowledged before the kill, still in the pipe
    assert child.returncode == -signal.SIGKILL
    assert len(acked) >= acks_before_kill, "the child did not get going"

    files = sorted(tmp_path.glob("audit.jsonl.*"), key=lambda p: -int(p.suffix[1:])) + [path]
    raw = [line for f in files for line in f.read_text().splitlines()]
    records, torn = [], []
    for number, line in enumerate(raw):
        try:
            records.append(json.loads(line))
        except ValueError:
            torn.append(number)
    assert torn in ([], [len(raw) - 1]), "only the final line may be torn"
    seqs = [r["seq"] for r in records]
    assert seqs == list(range(len(seqs))), "no gap, no duplicate: 0 (header), 1, 2, ..."
    assert set(acked) <= set(seqs), "every acknowledged record is in the file"
    if torn:  # the torn line is a record whose append never returned
        assert max(acked) <= seqs[-1]
    if max_bytes:
        assert len(files) > 2  # the kill came after rotations
    with AuditLog.open(path):  # the killed writer's lock died with it: the path is free
        pass
