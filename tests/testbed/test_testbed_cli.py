"""CLI: registration, lazy imports, collect/train/drive on a tiny cache."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

from deepguard.testbed import cli


def test_register_adds_subcommands() -> None:
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command"))
    for argv in (["collect"], ["train-ads", "--model", "chauffeur"], ["drive", "--guarded"]):
        assert callable(parser.parse_args(argv).func)


def test_import_is_light() -> None:
    code = (
        "import sys, deepguard.testbed, deepguard.testbed.cli; "
        "print('torch' in sys.modules, 'gymnasium' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False"]


def test_collect_train_drive(tmp_path, capsys) -> None:
    cache = str(tmp_path / "cache")
    assert cli.main(["collect", "--cache", cache, "--tracks", "1", "--steps", "40"]) == 0
    assert json.loads(capsys.readouterr().out.strip().splitlines()[-1])["frames"] == 20
    assert (
        cli.main(
            ["train-ads", "--cache", cache, "--model", "dave2", "--epochs", "1", "--threads", "1"]
        )
        == 0
    )
    capsys.readouterr()
    log = tmp_path / "run.csv"
    assert (
        cli.main(
            [
                "drive",
                "--cache",
                cache,
                "--model",
                "dave2",
                "--steps",
                "20",
                "--anomaly",
                "rain",
                "--log",
                str(log),
            ]
        )
        == 0
    )
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["steps"] == 20 and log.exists()
    assert cli.main(["drive", "--cache", cache, "--guarded", "--steps", "5"]) == 2
