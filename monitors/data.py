"""Frame loaders: ``.npz`` archives, folders of images, Udacity-simulator recordings.

A Udacity recording (as used by SelfOracle) is a ``driving_log.csv`` with the columns
``center, left, right, steering, throttle, brake, speed`` (with or without a header row) and an
``IMG/`` folder; image paths in the log are often absolute paths from the recording machine, so
they are resolved by file name inside ``IMG/`` when they do not exist as written.

>>> import numpy as np, tempfile, os
>>> d = tempfile.mkdtemp()
>>> np.savez(os.path.join(d, "f.npz"), frames=np.zeros((2, 4, 4, 3), np.uint8))
>>> load_frames(os.path.join(d, "f.npz")).shape
(2, 4, 4, 3)
"""

from __future__ import annotations

import csv
import os
from pathlib import Path, PureWindowsPath
from typing import NamedTuple

import numpy as np

from .errors import DataError

__all__ = ["IMAGE_SUFFIXES", "UdacityLog", "load_frames", "load_image_folder", "load_udacity"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")
_UDACITY_COLUMNS = ("center", "left", "right", "steering", "throttle", "brake", "speed")


class UdacityLog(NamedTuple):
    """A loaded Udacity recording: frames of one camera plus the driving signals."""

    frames: np.ndarray
    steering: np.ndarray
    throttle: np.ndarray
    brake: np.ndarray
    speed: np.ndarray
    paths: tuple[str, ...]


def _read_image(path: Path) -> np.ndarray:
    from PIL import Image

    try:
        with Image.open(path) as img:
            return np.asarray(img.convert("RGB"), dtype=np.uint8)
    except (OSError, ValueError) as exc:
        raise DataError(f"cannot read image {path}: {exc}") from None


def _stack(images: list[np.ndarray], where: str) -> np.ndarray:
    if not images:
        raise DataError(f"no frames in {where}")
    shapes = {im.shape for im in images}
    if len(shapes) != 1:
        raise DataError(f"frames in {where} have different shapes: {sorted(shapes)}")
    return np.stack(images)


def load_image_folder(folder: str | os.PathLike[str]) -> np.ndarray:
    """All images of a folder, sorted by file name, as ``(N, H, W, 3)`` uint8."""
    root = Path(folder)
    files = sorted(p for p in root.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    return _stack([_read_image(p) for p in files], str(root))


def _resolve(raw: str, base: Path) -> Path:
    raw = raw.strip()
    p = Path(raw)
    if not p.is_absolute():
        p = base / p
    if p.is_file():
        return p
    name = PureWindowsPath(raw).name if "\\" in raw else Path(raw).name
    candidate = base / "IMG" / name
    if candidate.is_file():
        return candidate
    raise DataError(f"image {raw!r} not found (looked in {base / 'IMG'})")


def load_udacity(path: str | os.PathLike[str], camera: str = "center") -> UdacityLog:
    """Load a Udacity-simulator recording (``driving_log.csv`` or the folder holding it).

    ``camera`` is ``center``, ``left`` or ``right``.
    """
    if camera not in ("center", "left", "right"):
        raise DataError(f"camera must be center, left or right, got {camera!r}")
    log = Path(path)
    if log.is_dir():
        log = log / "driving_log.csv"
    if not log.is_file():
        raise DataError(f"no driving_log.csv at {path}")
    with open(log, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and any(c.strip() for c in r)]
    if not rows:
        raise DataError(f"{log} is empty")
    header = [c.strip().lower() for c in rows[0]]
    if "center" in header:
        cols = {name: header.index(name) for name in _UDACITY_COLUMNS if name in header}
        rows = rows[1:]
    else:
        cols = {name: i for i, name in enumerate(_UDACITY_COLUMNS)}
    missing = [c for c in _UDACITY_COLUMNS if c not in cols]
    if missing:
        raise DataError(f"{log}: missing columns {missing}")
    base = log.parent
    images, paths = [], []
    signals: dict[str, list[float]] = {k: [] for k in ("steering", "throttle", "brake", "speed")}
    for n, row in enumerate(rows, start=1):
        try:
            p = _resolve(row[cols[camera]], base)
            for key in signals:
                signals[key].append(float(row[cols[key]]))
        except (IndexError, ValueError) as exc:
            raise DataError(f"{log}: row {n}: {exc}") from None
        images.append(_read_image(p))
        paths.append(str(p))
    return UdacityLog(
        frames=_stack(images, str(log)),
        steering=np.asarray(signals["steering"]),
        throttle=np.asarray(signals["throttle"]),
        brake=np.asarray(signals["brake"]),
        speed=np.asarray(signals["speed"]),
        paths=tuple(paths),
    )


def load_frames(path: str | os.PathLike[str], *, key: str | None = None) -> np.ndarray:
    """Frames from an ``.npz`` (array ``key``, default ``frames`` or the only array), an
    ``.npy``, a Udacity recording (``driving_log.csv`` or its folder) or a folder of images."""
    p = Path(path)
    if p.suffix == ".npz":
        with np.load(p, allow_pickle=False) as z:
            names = list(z.files)
            only = names[0] if len(names) == 1 else None
            name = key or ("frames" if "frames" in names else only)
            if name is None or name not in names:
                raise DataError(f"{p}: pick the frames array with key= (arrays: {names})")
            arr = z[name]
    elif p.suffix == ".npy":
        arr = np.load(p, allow_pickle=False)
    elif p.name == "driving_log.csv" or (p.is_dir() and (p / "driving_log.csv").is_file()):
        arr = load_udacity(p).frames
    elif p.is_dir():
        arr = load_image_folder(p)
    else:
        raise DataError(f"{p}: not an .npz/.npy, a Udacity log or an image folder")
    if arr.ndim != 4:
        raise DataError(f"{p}: frames must be (N, H, W, C), got shape {arr.shape}")
    return arr
