"""Udacity-recording loader, frame formats and the ``monitor`` CLI."""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from monitor_synth import fog, road_frames
from PIL import Image

from deepguard.monitors import DataError, Monitor, load_frames, load_udacity
from deepguard.monitors.cli import register


def write_udacity(root: Path, n: int = 6, header: bool = True, windows_paths: bool = False) -> None:
    img = root / "IMG"
    img.mkdir(parents=True)
    frames = road_frames(n, seed=3, shape=(16, 32, 3))
    rows = []
    for i in range(n):
        names = []
        for cam, shift in (("center", 0), ("left", 40), ("right", 80)):
            name = f"{cam}_2020_01_01_00_00_{i:02d}.jpg" if cam != "center" else f"c_{i:02d}.png"
            arr = np.clip(frames[i].astype(int) + shift, 0, 255).astype(np.uint8)
            Image.fromarray(arr).save(img / name)
            names.append(f"C:\\Users\\me\\rec\\IMG\\{name}" if windows_paths else f"IMG/{name}")
        rows.append(",".join(names + [f"{0.1 * i:.2f}", "0.5", "0.0", f"{20 + i}"]))
    lines = (["center,left,right,steering,throttle,brake,speed"] if header else []) + rows
    (root / "driving_log.csv").write_text("\n".join(lines) + "\n")
    return frames


@pytest.mark.parametrize("header, windows_paths", [(True, False), (False, True)])
def test_udacity_loader_reads_log_and_images(tmp_path: Path, header: bool, windows_paths: bool):
    frames = write_udacity(tmp_path / "rec", header=header, windows_paths=windows_paths)
    log = load_udacity(tmp_path / "rec")
    assert log.frames.shape == (6, 16, 32, 3) and log.frames.dtype == np.uint8
    np.testing.assert_array_equal(log.frames, frames)  # PNG centre frames are lossless
    np.testing.assert_allclose(log.steering, 0.1 * np.arange(6))
    np.testing.assert_allclose(log.speed, 20 + np.arange(6))
    assert load_udacity(tmp_path / "rec" / "driving_log.csv", camera="left").frames.shape[0] == 6
    np.testing.assert_array_equal(load_frames(tmp_path / "rec"), frames)


def test_udacity_loader_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="driving_log.csv"):
        load_udacity(tmp_path)
    write_udacity(tmp_path / "rec")
    (tmp_path / "rec" / "IMG" / "c_03.png").unlink()
    with pytest.raises(DataError, match="c_03.png"):
        load_udacity(tmp_path / "rec")
    with pytest.raises(DataError, match="camera"):
        load_udacity(tmp_path / "rec", camera="top")


def test_load_frames_npz_and_image_folder(tmp_path: Path) -> None:
    frames = road_frames(4, shape=(8, 8, 3))
    np.savez(tmp_path / "a.npz", frames=frames, other=np.zeros(3))
    np.testing.assert_array_equal(load_frames(tmp_path / "a.npz"), frames)
    folder = tmp_path / "imgs"
    folder.mkdir()
    for i, f in enumerate(frames):
        Image.fromarray(f).save(folder / f"{i:03d}.png")
    np.testing.assert_array_equal(load_frames(folder), frames)
    np.savez(tmp_path / "b.npz", x=frames, y=frames)
    with pytest.raises(DataError, match="key="):
        load_frames(tmp_path / "b.npz")


def run_cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="deepguard")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_train_calibrate_score(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    nominal = road_frames(300, seed=0)
    np.savez(tmp_path / "nominal.npz", frames=nominal)
    np.savez(tmp_path / "cal.npz", frames=road_frames(120, seed=4))
    np.savez(tmp_path / "fog.npz", frames=fog(road_frames(60, seed=5)))
    out = tmp_path / "mon"
    common = ["--threads", "1"]
    assert (
        run_cli(
            [
                "monitor",
                "train",
                str(tmp_path / "nominal.npz"),
                "--detector",
                "vae",
                "--out",
                str(out),
                "--epochs",
                "4",
                "--val-fraction",
                "0.2",
                "--crop",
                "0",
                "4",
                "0",
                "0",
                "--resize",
                "18x24",
                "--horizon",
                "2",
                "--quiet",
                *common,
            ]
        )
        == 0
    )
    trained = json.loads(capsys.readouterr().out)
    assert trained["detector"] == "vae" and len(trained["cuts"]) == 4
    assert (
        run_cli(["monitor", "calibrate", str(tmp_path / "cal.npz"), "--monitor", str(out), *common])
        == 0
    )
    cal = json.loads(capsys.readouterr().out)
    assert cal["n"] == 120 and cal["cuts"] != trained["cuts"]
    assert Monitor.load(out).bands.cuts == tuple(cal["cuts"])
    csv = tmp_path / "scores.csv"
    assert (
        run_cli(
            [
                "monitor",
                "score",
                str(tmp_path / "fog.npz"),
                "--monitor",
                str(out),
                "--out",
                str(csv),
                *common,
            ]
        )
        == 0
    )
    summary = json.loads(capsys.readouterr().out)
    assert summary["frames"] == 60 and summary["flagged"] > 0.9
    assert csv.read_text().splitlines()[0] == "frame,error,score,band,zone"


def test_cli_module_does_not_import_torch() -> None:
    code = "import sys, deepguard.monitors.cli; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


@pytest.fixture
def no_training(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any training fails the test: the command must stop before it."""
    from deepguard.monitors import Detector

    def fit(*args: object, **kwargs: object) -> None:
        raise AssertionError("training started")

    monkeypatch.setattr(Detector, "fit", fit)


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--spec", "no/such/spec.yaml"], "spec"),
        (["--out", "{tmp}/a_file"], "exists and is not a folder"),
        (["--out", "{tmp}/a_file/sub"], "is not a folder"),
        (["--val-fraction", "0.0"], None),  # argparse: exit 2, usage
        (["--resize", "12xabc"], None),
        (["--horizon", "0"], None),
        (["--crop", "0", "99", "0", "0"], "crop"),
    ],
)
def test_cli_train_checks_inputs_before_training(
    tmp_path: Path, capsys: pytest.CaptureFixture, no_training: None, extra: list, message
) -> None:
    from deepguard.monitors.cli import main

    np.savez(tmp_path / "nominal.npz", frames=road_frames(40, seed=0))
    (tmp_path / "a_file").write_text("not a folder")
    extra = [e.replace("{tmp}", str(tmp_path)) for e in extra]
    argv = ["monitor", "train", str(tmp_path / "nominal.npz"), "--out", str(tmp_path / "m")]
    if message is None:
        with pytest.raises(SystemExit) as info:
            main([*argv, *extra])
        assert info.value.code == 2
        return
    assert main([*argv, *extra, "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("error:") and "\n" not in err and message in err


def test_cli_score_and_calibrate_check_outputs_first(
    tmp_path: Path, capsys: pytest.CaptureFixture, trained: dict
) -> None:
    from deepguard.monitors.cli import main
    from deepguard.specs import load_spec, shipped_spec_path

    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    saved = Monitor.from_detector(trained["sae"], spec).save(tmp_path / "m")
    np.savez(tmp_path / "f.npz", frames=road_frames(30, seed=1))
    missing = str(tmp_path / "no" / "scores.csv")
    assert (
        main(
            ["monitor", "score", str(tmp_path / "f.npz"), "--monitor", str(saved)]
            + ["--out", missing]
        )
        == 2
    )
    assert "does not exist" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    argv = ["monitor", "calibrate", str(tmp_path / "f.npz"), "--monitor", str(saved)]
    assert main([*argv, "--out", str(tmp_path / "file")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main([*argv, "--spec", str(tmp_path / "nope.yaml")]) == 2
    assert "nope.yaml" in capsys.readouterr().err
    assert main(["monitor", "score", str(tmp_path / "f.npz"), "--monitor", str(tmp_path)]) == 2
    assert "no monitor.json" in capsys.readouterr().err
