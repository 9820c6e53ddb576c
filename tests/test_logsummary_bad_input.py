"""``deepguard log summarize`` never trusts its input: special files are refused, lines are
streamed with a bounded length, garbage is reported as garbage (exit 1), a bad line fails only
itself, ``--json`` is strict JSON and the text escapes control characters."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest

from deepguard.enforcer.cli import main as cli_main
from deepguard.enforcer.logsummary import MAX_KEYS, MAX_LINE_BYTES, audit_files, summarize_audit

OPEN = json.dumps({"kind": "open", "seq": 0}) + "\n"


def decision(seq: int, **fields: object) -> str:
    record = {"kind": "decision", "seq": seq, "state": "L1", "level": 1, "band": "B1"}
    return json.dumps(record | fields) + "\n"


def strict(text: str) -> dict:
    def refuse(constant: str) -> None:
        raise ValueError(f"not JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="needs FIFOs")
def test_special_files_are_refused_in_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    fifo = tmp_path / "audit.jsonl"
    os.mkfifo(fifo)  # nobody writes to it: reading would hang
    for path, kind in (
        (fifo, "a FIFO"),
        (Path("/dev/zero"), "a character device"),
        (tmp_path, "a directory"),
    ):
        assert cli_main(["log", "summarize", str(path)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and f"not a regular file ({kind})" in err, err


def test_garbage_is_reported_as_garbage(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    nul = tmp_path / "nul.jsonl"
    nul.write_bytes(b"\0" * (3 * MAX_LINE_BYTES))  # one line, longer than any record
    text = tmp_path / "text.jsonl"
    text.write_text('hello\nworld\n[1, 2]\n{"seq": true}\n')
    empty = tmp_path / "empty.jsonl"
    empty.write_bytes(b"")
    for path, bad in ((nul, 1), (text, 4), (empty, 0)):
        assert cli_main(["log", "summarize", str(path)]) == 1
        captured = capsys.readouterr()
        assert f"no audit record in {path} ({bad} unreadable line(s))" in captured.err
        assert f"unreadable lines: {bad}" in captured.out


def test_an_overlong_line_is_one_bad_line_skipped_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    with path.open("w") as out:
        out.write(OPEN + decision(1))
        out.write('{"seq": 2, "reason": "' + "x" * (16 * MAX_LINE_BYTES) + '"}\n')
        out.write(decision(3))
    tracemalloc.start()
    summary = summarize_audit([path])
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 6 * MAX_LINE_BYTES, f"held {peak} bytes for a 16 MB line"
    assert summary["decisions"] == 2 and summary["unreadable_lines"] == 1
    assert summary["torn_lines"] == [{"file": "audit.jsonl", "line": 3, "final": False}]


def test_a_deeply_nested_line_fails_only_itself(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "audit.jsonl"
    nested = '{"seq": 2, "edit": ' + "[" * 200_000 + "]" * 200_000 + "}\n"
    path.write_text(OPEN + decision(1) + nested + decision(3))
    summary = summarize_audit([path])
    assert summary["decisions"] == 2 and summary["damaged_lines"] == 1
    assert cli_main(["log", "summarize", str(path)]) == 1  # damage, located
    assert f"{path.name}:3" in capsys.readouterr().out


def test_json_output_is_strict_json(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "audit.jsonl"
    rows = [decision(1, wall_time=float("nan"), escalated=True, step=float("inf"))]
    rows.append(decision(2, wall_time=float("-inf"), level=float("nan")))
    path.write_text(OPEN + "".join(rows))
    assert cli_main(["log", "summarize", "--json", str(path)]) == 0
    summary = strict(capsys.readouterr().out)
    assert summary["escalations"]["first"]["wall_time"] == "NaN"
    assert summary["escalations"]["first"]["step"] == "Infinity"
    assert summary["first_wall_time"] is None and "nan" in summary["by_level"]


def test_control_characters_are_escaped_on_the_terminal(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    path = tmp_path / "audit.jsonl"
    evil = "\x1b]0;owned\x07\x1b[2J\r\u202e"
    path.write_text(OPEN + decision(1, state=evil, reason=evil, escalated=True, band=evil))
    assert cli_main(["log", "summarize", str(path)]) == 0
    out = capsys.readouterr().out
    assert not any(c in out for c in "\x1b\x07\r\u202e")
    assert "\\x1b]0;owned\\x07\\x1b[2J\\r\\u202e" in out
    assert cli_main(["log", "summarize", "--json", str(path)]) == 0
    assert "\x1b" not in capsys.readouterr().out  # JSON escapes them itself


def test_tables_and_lists_stay_bounded(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    rows = [decision(2 * i + 1, state=f"S{i}" + "y" * 1000, escalated=True) for i in range(3000)]
    path.write_text(OPEN + "".join(rows) + "garbage\n" * 500 + decision(99_999))
    s = summarize_audit([path])
    assert len(s["by_state"]) == MAX_KEYS + 1 and s["by_state"]["(other)"] == 3001 - MAX_KEYS
    assert max(len(k) for k in s["by_state"]) <= 200
    assert s["gap_count"] == 3000 and len(s["gaps"]) == 100
    assert s["unreadable_lines"] == 500 and len(s["torn_lines"]) == 100
    assert s["escalations"]["count"] == 3000 and s["escalations"]["last"]["seq"] == 5999


def test_backups_are_found_past_a_missing_one(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    for k in (1, 3, 12):
        path.with_name(f"audit.jsonl.{k}").write_text(decision(100 - k))
    path.with_name("audit.jsonl.old").write_text("not a backup\n")
    assert [p.name for p in audit_files(path, backups=True)] == [
        "audit.jsonl.12",
        "audit.jsonl.3",
        "audit.jsonl.1",
        "audit.jsonl",
    ]


CHILD = """
import resource, sys
from deepguard.enforcer.cli import main
rc = main(["log", "summarize", "--json", sys.argv[1]])
try:  # VmHWM: this process's own peak (ru_maxrss would carry the forking parent's peak)
    status = open("/proc/self/status").read().split("VmHWM:")[1]
    peak_mb = int(status.split()[0]) // 1024
except (OSError, IndexError):
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss // 1024
print(peak_mb, rc, file=sys.stderr)
"""


def summarize_in_a_child(path: Path) -> tuple[int, int]:
    """(peak RSS in MB, exit code) of ``log summarize`` of ``path`` in a fresh process."""
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(path)], capture_output=True, text=True, timeout=1800
    )
    rss_mb, rc = map(int, done.stderr.split()[-2:])
    return rss_mb, rc


def write_records(path: Path, size: int) -> int:
    """A valid-looking audit log of about ``size`` bytes; returns its record count."""
    seq = 0
    with path.open("w") as out:
        out.write(OPEN)
        while out.tell() < size:
            block = "".join(
                decision(
                    seq + i,
                    reason=f"B2 score 0.0{i % 97}",
                    wall_time=1.7e9 + seq + i,
                    step=seq + i,
                    edit={"handover": i % 500 == 0},
                )
                for i in range(1, 5001)
            )
            out.write(block)
            seq += 5000
    return seq


def test_many_short_lines_stay_in_bounded_memory(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    path.write_bytes(OPEN.encode() + b"x\n" * 500_000)
    rss_mb, rc = summarize_in_a_child(path)
    assert rc == 1 and rss_mb < 100, f"{rss_mb} MB"


@pytest.mark.slow
def test_a_one_gigabyte_log_is_summarized_under_100_mb(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    count = write_records(path, 1 << 30)
    rss_mb, rc = summarize_in_a_child(path)
    path.unlink()
    print(f"\n1 GB log ({count} records): peak RSS {rss_mb} MB, exit {rc}")
    assert rc == 0 and rss_mb < 100, f"{rss_mb} MB"
