"""Audit rotation under concurrent writers: threads sharing one log lose no acknowledged record;
a second writer on a path (another log, another process) is refused at open, naming the path
and the holder's pid; backups are bounded and rotation renames only the files that exist."""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from deepguard.enforcer import AuditLog, Enforcer, EnforcerError, compile_spec
from deepguard.enforcer.audit import MAX_BACKUPS
from deepguard.enforcer.audit_sink import lock_path
from deepguard.enforcer.logsummary import audit_files, summarize_audit
from deepguard.specs import load_spec, shipped_spec_path

SPEC = load_spec(shipped_spec_path())
AUTOMATON = compile_spec(SPEC)
BANDS = SPEC.signals["novelty"].resolve()
SCORES = (0.051, 0.06, 0.09, float("nan"), 0.0, 0.07)


def seqs_on_disk(path: Path) -> list[int]:
    return [
        json.loads(line)["seq"]
        for f in audit_files(path, backups=True)
        for line in f.read_text().splitlines()
    ]


def test_threads_sharing_one_rotating_log_lose_no_acknowledged_record(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    log = AuditLog.open(path, max_bytes=20_000, backups=MAX_BACKUPS, fsync="never")
    acked: list[list[int]] = [[] for _ in range(4)]
    errors: list[BaseException] = []

    def run(k: int) -> None:
        enforcer = Enforcer(AUTOMATON, bands=BANDS, audit=log)
        try:
            for i in range(1500):
                enforcer.step(SCORES[(i + k) % 6], (0.0, 0.5, 0.0), 6.0)
                acked[k].append(log.last_seq)
            for _ in range(200):
                acked[k].append(log.note("unproved", spec="t", thread=k))
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=run, args=(k,)) for k in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    log.close()
    assert errors == [] and log.sink_failures == 0
    seqs = seqs_on_disk(path)
    assert len(audit_files(path, backups=True)) > 20  # many rotations happened
    assert seqs == list(range(log.last_seq + 1)), "every record once, in order, no gap"
    assert log.last_seq == 4 * 1700 and {s for a in acked for s in a} <= set(seqs)
    summary = summarize_audit(audit_files(path, backups=True))
    assert summary["gaps"] == [] and summary["notes"] == {"unproved": 800}


def test_a_second_log_on_the_same_path_is_refused_naming_the_holder(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    with AuditLog.open(path, max_bytes=2000):
        with pytest.raises(EnforcerError, match=rf"{path}.*pid {os.getpid()} \(this process\)"):
            AuditLog.open(path)
    with AuditLog.open(path) as again:  # closed: the path is free again
        again.note("unproved", spec="x")
    assert not lock_path(path).exists()  # the lock file goes with the last writer
    other = AuditLog.open(tmp_path / "other.jsonl")  # another path is another writer
    other.close()


def test_a_log_dropped_without_close_frees_its_path(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    log = AuditLog.open(path)
    del log
    gc.collect()
    AuditLog.open(path).close()


def test_a_second_process_on_the_same_path_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    child = (
        "import sys\n"
        "from deepguard.enforcer import AuditLog, EnforcerError\n"
        "try:\n    AuditLog.open(sys.argv[1])\n"
        "except EnforcerError as exc:\n    print(exc); sys.exit(3)\n"
    )
    with AuditLog.open(path):
        done = subprocess.run(
            [sys.executable, "-c", child, str(path)], capture_output=True, text=True, timeout=60
        )
    assert done.returncode == 3, done.stderr
    assert str(path) in done.stdout and f"by pid {os.getpid()};" in done.stdout
    assert "one writer per audit file" in done.stdout


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_a_forked_child_cannot_write_to_its_parents_log(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    with AuditLog.open(path) as log:
        pid = os.fork()
        if pid == 0:  # the child: its write is refused (counted), its close frees nothing
            log.note("unproved", spec="child")
            ok = log.sink_failures == 1 and "forked" in str(log.last_sink_error)
            log.close()
            os._exit(0 if ok else 1)
        assert os.waitpid(pid, 0)[1] == 0
        assert lock_path(path).exists()
        with pytest.raises(EnforcerError, match="already open"):
            AuditLog.open(path)  # the parent still holds the path
        log.note("unproved", spec="parent")
    assert [r.get("spec") for r in map(json.loads, path.read_text().splitlines())] == [
        None,
        "parent",
    ]


def test_backups_are_bounded() -> None:
    with pytest.raises(ValueError, match=f"backups must be in 0..{MAX_BACKUPS}, got 100000"):
        AuditLog.open("/tmp/never-created.jsonl", backups=100_000)
    with pytest.raises(ValueError, match="backups"):
        AuditLog.open("/tmp/never-created.jsonl", backups=-1)
    assert not Path("/tmp/never-created.jsonl").exists()


def test_rotation_renames_only_the_backups_that_exist(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "audit.jsonl"
    for k in (1, 2, 3):
        path.with_name(f"audit.jsonl.{k}").write_text(json.dumps({"seq": -k}) + "\n")
    renames: list[str] = []
    real = Path.replace

    def counted(self: Path, target: str | os.PathLike[str]) -> Path:
        renames.append(self.name)
        return real(self, target)

    with AuditLog.open(path, max_bytes=1000, backups=MAX_BACKUPS, fsync="never") as log:
        monkeypatch.setattr(Path, "replace", counted)
        while not renames:
            log.note("unproved", spec="x" * 100)
    assert renames == ["audit.jsonl.3", "audit.jsonl.2", "audit.jsonl.1", "audit.jsonl"]
    assert path.with_name("audit.jsonl.4").exists()
