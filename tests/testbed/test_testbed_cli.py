"""CLI: registration, lazy imports, collect/train/drive on a tiny cache, and bad input
refused in one line (exit 2) before anything is trained or driven."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import pytest

from deepguard.testbed import cli


def test_register_adds_subcommands() -> None:
    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command"))
    for argv in (
        ["collect"],
        ["train-ads", "--model", "chauffeur"],
        ["drive", "--guarded"],
        ["demo", "--quick"],
        ["evaluate", "--campaign", "c.yaml"],
    ):
        assert callable(parser.parse_args(argv).func)


def test_ads_choices_are_the_models_the_campaign_accepts() -> None:
    from typing import get_args

    from deepguard.testbed.config import CampaignConfig
    from deepguard.testbed.models import MODEL_NAMES

    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command"))
    for name in MODEL_NAMES:
        assert parser.parse_args(["drive", "--model", name]).model == name
    (ads,) = get_args(CampaignConfig.model_fields["ads"].annotation)[:1]
    assert get_args(ads) == MODEL_NAMES


def test_import_is_light() -> None:
    code = (
        "import sys, deepguard.testbed, deepguard.testbed.cli; "
        "print('torch' in sys.modules, 'gymnasium' in sys.modules, 'numpy' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "False", "False"]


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


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the facade; assert exit 2 and a one-line message; return it."""
    from deepguard.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


def test_bad_input_is_refused_before_work(tmp_path: Path, capsys) -> None:
    cache = str(tmp_path / "cache")
    a_file = tmp_path / "file"
    a_file.write_text("")
    assert "c.yaml" in _refused(["evaluate", "--campaign", str(tmp_path / "c.yaml")], capsys)
    bad = tmp_path / "bad.yaml"
    bad.write_text("ads: [tesla]\n")
    assert "ads" in _refused(["evaluate", "--campaign", str(bad), "--cache", cache], capsys)
    out = str(a_file / "out")
    assert "is a file" in _refused(["demo", "--quick", "--out", out, "--cache", cache], capsys)
    assert "cache" in _refused(["demo", "--quick", "--cache", str(a_file)], capsys)
    drive = ["drive", "--cache", cache, "--steps", "5"]
    assert "smog" in _refused([*drive, "--anomaly", "smog"], capsys)
    assert "spec" in _refused([*drive, "--spec", "nope"], capsys)
    assert "also reads cte" in _refused([*drive, "--guarded", "--spec", "deepguard-aware"], capsys)
    assert "folder" in _refused([*drive, "--log", str(tmp_path)], capsys)
    assert "Monitor" in _refused([*drive, "--guarded"], capsys)
    assert "steps" in _refused(["collect", "--cache", cache, "--steps", "0"], capsys)
    quick = ["demo", "--quick", "--cache", cache, "--out", str(tmp_path / "o")]
    assert "mine.yaml" in _refused([*quick, "--guard", str(tmp_path / "mine.yaml")], capsys)
    lidar = tmp_path / "lidar.yaml"
    spec = Path("examples/specs/v2-two-signals.yaml").read_text()
    lidar.write_text(spec.replace("uncertainty", "lidar"))
    assert "lidar" in _refused([*quick, "--guard", str(lidar)], capsys)
    broken = tmp_path / "broken.yaml"
    broken.write_text(spec.replace("cuts: {B1: 0.2", "cuts: {B1: -0.2"))
    assert "broken.yaml:12:" in _refused([*quick, "--guard", str(broken)], capsys)
    assert not (tmp_path / "cache").exists() or not any((tmp_path / "cache").iterdir())
