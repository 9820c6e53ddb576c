"""A saved monitor: one folder with ``monitor.json`` (the metadata) and ``weights.pt`` (the
detector's ``state_dict``), both integrity-checked when loaded.

``weights_sha256`` is the sha256 of the weights file; ``metadata_sha256`` is the sha256 of the
canonical JSON (keys sorted, no whitespace, ASCII) of every other field of ``monitor.json``, so
an edited cut point, filter coefficient or calibration is refused like corrupted weights. The
weights file must lie inside the folder: ``weights_file`` is a relative path without ``..``,
and a symbolic link that leads out of the folder is refused. The hashes detect corruption and
hand edits; they do not authenticate the artifact (whoever can write the folder can recompute
them), so keep monitors where only their owner can write. Files of format version 1 (saved
before the metadata was hashed) are refused: train the monitor again.

>>> metadata_digest({"b": 1, "a": [0.5]}) == metadata_digest({"a": [0.5], "b": 1})
True
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path, PurePosixPath, PureWindowsPath
from typing import Any, Literal

import torch
from pydantic import BaseModel, ConfigDict, ValidationError, field_validator

from deepguard.specs import ResolvedBands, Signal

from .backends import BackendName
from .calibration import GammaCalibration
from .detectors.config import DetectorMeta
from .errors import ArtifactError, one_line
from .filters import FilterMeta

__all__ = [
    "FORMAT",
    "FORMAT_VERSION",
    "METADATA_FILE",
    "WEIGHTS_FILE",
    "MonitorMeta",
    "file_sha256",
    "load_artifact",
    "metadata_digest",
    "save_artifact",
]

METADATA_FILE = "monitor.json"
WEIGHTS_FILE = "weights.pt"
FORMAT = "deepguard-monitor"
#: 2: ``metadata_sha256`` added (version 1 files are refused).
FORMAT_VERSION = 2
#: Longest ``weights_file`` accepted (one file name on common file systems).
MAX_WEIGHTS_NAME = 255


class MonitorMeta(BaseModel):
    """The JSON metadata saved next to the weights."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    format: Literal["deepguard-monitor"] = FORMAT
    format_version: int = FORMAT_VERSION
    detector: DetectorMeta
    filter: FilterMeta
    bands: ResolvedBands
    spec_bands: Signal | None = None
    calibration: GammaCalibration | None = None
    weights_file: str = WEIGHTS_FILE
    weights_sha256: str
    torch_version: str
    #: The scoring backend the monitor was saved with (``Monitor.load`` may choose another).
    backend: BackendName = "torch"
    #: sha256 of the canonical JSON of all other fields (see :func:`metadata_digest`).
    metadata_sha256: str = ""

    @field_validator("weights_file")
    @classmethod
    def _inside_folder(cls, value: str) -> str:
        parts = set(PurePosixPath(value).parts) | set(PureWindowsPath(value).parts)
        absolute = PurePosixPath(value).is_absolute() or PureWindowsPath(value).is_absolute()
        if not value or absolute or ".." in parts or PureWindowsPath(value).drive:
            raise ValueError(f"weights_file {value!r} must be a relative path inside the folder")
        if any(ord(c) < 32 or c == "\x7f" for c in value):
            raise ValueError(f"weights_file {value!r} holds a control character (NUL?)")
        if len(value) > MAX_WEIGHTS_NAME:
            raise ValueError(
                f"weights_file is {len(value)} characters long, over {MAX_WEIGHTS_NAME}"
            )
        return value


def file_sha256(path: Path) -> str:
    """sha256 of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def metadata_digest(raw: dict[str, Any]) -> str:
    """sha256 of the canonical JSON of a metadata mapping, ``metadata_sha256`` left out."""
    body = {k: v for k, v in raw.items() if k != "metadata_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode("ascii")).hexdigest()


def save_artifact(
    directory: str | os.PathLike[str], meta: MonitorMeta, state_dict: dict[str, torch.Tensor]
) -> Path:
    """Write the weights, then ``monitor.json`` with both hashes filled in; returns the folder."""
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    weights = out / WEIGHTS_FILE
    torch.save(state_dict, weights)
    meta = meta.model_copy(
        update={
            "weights_file": WEIGHTS_FILE,
            "weights_sha256": file_sha256(weights),
            "format_version": FORMAT_VERSION,
        }
    )
    raw = json.loads(meta.model_dump_json())
    raw["metadata_sha256"] = metadata_digest(raw)
    (out / METADATA_FILE).write_text(json.dumps(raw, indent=2) + "\n")
    return out


def _read_metadata(meta_path: Path) -> MonitorMeta:
    """Parse ``monitor.json``, refusing an unhashed, edited or invalid one."""
    try:
        raw = json.loads(meta_path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError, OSError, RecursionError) as exc:
        raise ArtifactError(f"{meta_path}: invalid monitor metadata: {exc!s:.300}") from None
    if not isinstance(raw, dict):
        raise ArtifactError(f"{meta_path}: invalid monitor metadata: not a JSON object")
    stored = raw.get("metadata_sha256")
    if not stored:
        raise ArtifactError(
            f"{meta_path} has no metadata_sha256 (format version "
            f"{raw.get('format_version', '?')}; this deepguard reads version {FORMAT_VERSION}): "
            "train the monitor again"
        )
    digest = metadata_digest(raw)
    if digest != stored:
        raise ArtifactError(
            f"{meta_path}: metadata sha256 {digest[:16]}… does not match the recorded "
            f"{str(stored)[:16]}…: the file was edited or corrupted"
        )
    try:
        meta = MonitorMeta.model_validate(raw)
    except ValidationError as exc:
        raise ArtifactError(f"{meta_path}: invalid monitor metadata: {one_line(exc)}") from None
    if meta.format_version != FORMAT_VERSION:
        raise ArtifactError(
            f"{meta_path}: format version {meta.format_version}, this deepguard reads "
            f"version {FORMAT_VERSION}"
        )
    return meta


def _weights_path(src: Path, meta: MonitorMeta, meta_path: Path) -> Path:
    """The weights file named by the metadata, checked to lie inside ``src``; a path the OS
    cannot use (a symbolic-link loop, a name too long, unreadable) is an ``ArtifactError``."""
    weights = src / meta.weights_file
    try:
        inside = weights.resolve().is_relative_to(src.resolve())
        if inside and weights.is_file():
            digest = file_sha256(weights)
    except (OSError, RuntimeError, ValueError) as exc:
        why = "a symbolic-link loop" if isinstance(exc, RuntimeError) else str(exc)
        raise ArtifactError(
            f"{meta_path} names {meta.weights_file!r}, which cannot be read: {why}"
        ) from None
    if not inside:
        raise ArtifactError(
            f"{meta_path} names {meta.weights_file}, which leads out of {src} (a symbolic link?)"
        )
    if not weights.is_file():
        raise ArtifactError(f"{meta_path} names {meta.weights_file}, which is missing")
    if digest != meta.weights_sha256:
        raise ArtifactError(
            f"{weights}: sha256 {digest[:16]}… does not match the metadata "
            f"({meta.weights_sha256[:16]}…): the weights are corrupted or from another monitor"
        )
    return weights


def load_artifact(
    directory: str | os.PathLike[str],
) -> tuple[MonitorMeta, dict[str, torch.Tensor], Path]:
    """Read and check a saved monitor: its metadata, the weights and the weights' path.

    >>> load_artifact("/nonexistent")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    deepguard.monitors.errors.ArtifactError: no monitor.json in /nonexistent
    """
    src = Path(directory)
    meta_path = src / METADATA_FILE
    if not meta_path.is_file():
        raise ArtifactError(f"no {METADATA_FILE} in {src}")
    meta = _read_metadata(meta_path)
    weights = _weights_path(src, meta, meta_path)
    try:
        state = torch.load(weights, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise ArtifactError(f"{weights}: cannot load weights: {exc}") from None
    return meta, state, weights
