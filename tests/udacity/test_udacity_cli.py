"""The commands: ``serve udacity --help``, a light import, ``train-udacity``, and a real
``serve udacity`` process driven by ``replay-udacity`` that stops on Ctrl-C by itself."""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from deepguard.testbed.recording import read_run
from deepguard.testbed.udacity import cli


def test_serve_udacity_help_names_its_options(capsys) -> None:
    parser = argparse.ArgumentParser(prog="deepguard")
    cli.register(parser.add_subparsers(dest="command"))
    with pytest.raises(SystemExit) as exit_:
        parser.parse_args(["serve", "udacity", "--help"])
    assert exit_.value.code == 0
    out = capsys.readouterr().out
    for option in ("--ads", "--monitor", "--spec", "--port", "--log"):
        assert option in out


def test_import_is_light() -> None:
    code = (
        "import sys, deepguard.testbed.udacity.cli; "
        "print(*(m in sys.modules for m in ('torch', 'numpy', 'socketio', 'eventlet')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False"] * 4


def test_train_udacity_on_a_recording(recording: Path, tmp_path: Path, capsys) -> None:
    argv = ["train-udacity", "--data", str(recording), "--out", str(tmp_path / "ads")]
    argv += ["--epochs", "1", "--max-samples", "32", "--threads", "1", "--quiet"]
    assert cli.main(argv) == 0
    summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert Path(summary["ads"]).is_file() and summary["model"] == "dave2"
    assert (tmp_path / "ads" / "ads-dave2.pt").is_file()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--spec", "no-such-spec"], "no-such-spec"),
        (["--ads", "/nonexistent"], "train-udacity"),
        (["--monitor", "/nonexistent"], "monitor.json"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(argv, message, ads_dir, monitor_dir, tmp_path, capsys):
    base = {"--ads": str(ads_dir), "--monitor": str(monitor_dir), "--spec": "deepguard-calibrated"}
    base.update(dict(zip(argv[::2], argv[1::2])))
    args = ["serve", "udacity", *(x for kv in base.items() for x in kv)]
    args += ["--log", str(tmp_path / "run.csv"), "--port", "0", "--duration", "0"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error:") and message in err


def test_serve_udacity_in_a_process_of_its_own(ads_dir, monitor_dir, unseen, tmp_path, capsys):
    log = tmp_path / "run.csv"
    argv = [sys.executable, "-m", "deepguard.testbed.udacity.cli", "serve", "udacity"]
    argv += ["--ads", str(ads_dir), "--monitor", str(monitor_dir), "--spec", "deepguard-calibrated"]
    argv += ["--port", "0", "--log", str(log), "--duration", "120"]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        listening = json.loads(proc.stdout.readline())  # printed once the port is bound
        host, port = listening["listening"].split(":")
        assert host == "127.0.0.1"
        replayed = ["replay-udacity", "--data", str(unseen), "--port", port, "--limit", "12"]
        assert cli.main(replayed) == 0
        summary = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert summary["frames"] == 12 - 5  # the first five (warm-up) are not timed
        proc.send_signal(signal.SIGINT)  # Ctrl-C: closes the connections and the logs
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    stopped = json.loads(out.strip().splitlines()[-1])
    assert stopped["stopped"] == "interrupted" and stopped["frames"] == 12
    assert len(read_run(log)["frameId"]) == 12
    assert Path(listening["audit"]).read_text().startswith('{"kind": "open"')
