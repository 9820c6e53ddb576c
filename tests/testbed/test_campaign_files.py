"""Campaign files and names (issue 20, item 4): a campaign file is read like a spec file (special
files refused unread, size bounded), its name is one plain file-name token (the output folder
``runs/<name>`` never leaves ``runs/``), and a campaign that would drive nothing is refused,
each error naming the field and its YAML line."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from deepguard.specs import SpecError
from deepguard.testbed.config import CampaignConfig, load_campaign


def _refused(argv: list[str], capsys: pytest.CaptureFixture[str]) -> str:
    """Run the CLI; assert exit 2 and a one-line message; return it."""
    from deepguard.cli import main

    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    return err


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no FIFOs here")
def test_a_fifo_campaign_file_is_refused_unread(tmp_path: Path) -> None:
    fifo = tmp_path / "campaign.yaml"
    os.mkfifo(fifo)  # opening it for reading would block forever without a writer
    with pytest.raises(SpecError, match="not a regular file \\(a FIFO\\)") as info:
        load_campaign(fifo)
    assert info.value.source == str(fifo) and "campaign" in str(info.value)


@pytest.mark.skipif(not Path("/dev/zero").exists(), reason="no /dev/zero here")
def test_a_device_campaign_file_is_refused_unread() -> None:
    with pytest.raises(SpecError, match="character device"):
        load_campaign("/dev/zero")  # read whole, it would end in MemoryError


def test_a_huge_or_binary_campaign_file_is_refused(tmp_path: Path) -> None:
    from deepguard.specs.yaml_documents import MAX_SPEC_BYTES

    huge = tmp_path / "huge.yaml"
    huge.write_bytes(b"#" * (MAX_SPEC_BYTES + 1))
    with pytest.raises(SpecError, match="cannot read campaign"):
        load_campaign(huge)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(SpecError, match="UTF-8"):
        load_campaign(binary)
    with pytest.raises(SpecError, match="a directory"):
        load_campaign(tmp_path)


@pytest.mark.parametrize(
    "name", ["/abs/path", "../../x", "..", ".", "a/b", "a\\\\b", "", "-rf", "x" * 65, "ü"]
)
def test_a_campaign_name_that_is_not_a_plain_file_name_is_refused(
    tmp_path: Path, name: str
) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(f'detectors: [vae]\nname: "{name}"\n')
    with pytest.raises(SpecError, match="not a plain file name") as info:
        load_campaign(path)
    assert info.value.field == "name" and info.value.line == 2
    with pytest.raises(ValueError, match="not a plain file name"):
        CampaignConfig(name=name)


def test_plain_names_are_kept() -> None:
    for name in ("demo", "demo-quick", "aware_v2.1", "A1"):
        assert CampaignConfig(name=name).name == name


@pytest.mark.parametrize("field", ["test_tracks", "ads", "anomalies"])
def test_a_campaign_file_that_drives_nothing_is_refused(tmp_path: Path, field: str) -> None:
    path = tmp_path / "c.yaml"
    path.write_text(f"name: empty\n{field}: []\n")
    with pytest.raises(SpecError, match="nothing to drive") as info:
        load_campaign(path)
    assert info.value.field == field and info.value.line == 2


def test_the_cli_refuses_an_escaping_name_before_creating_any_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    cache = str(tmp_path / "cache")
    for name, escaped in (("../../x", tmp_path / "x"), (str(tmp_path / "abs"), tmp_path / "abs")):
        path = tmp_path / "c.yaml"
        path.write_text(f"name: {name}\n")
        err = _refused(["evaluate", "--campaign", str(path), "--cache", cache], capsys)
        assert "c.yaml:1:" in err and "name" in err
        assert not escaped.exists()
    empty = tmp_path / "empty.yaml"
    empty.write_text("name: empty\ntest_tracks: []\n")
    assert "test_tracks" in _refused(["evaluate", "--campaign", str(empty)], capsys)
    assert not (work / "runs").exists() and not (tmp_path / "cache").exists()
