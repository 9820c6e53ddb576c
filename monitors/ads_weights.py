"""The saved form of an uncertainty stage's ADS: the weights file it was stepped with, by path and
sha256 (never the weights themselves), and the checks a reload makes (the same preprocess
function, the same model classes, the recorded file unchanged).

Used by :mod:`deepguard.monitors.uncertainty` (``config`` / ``from_config``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from .errors import SignalError

PathLike = str | os.PathLike[str]


def callable_name(fn: Any) -> str:
    fn = getattr(fn, "func", fn)  # functools.partial
    module = getattr(fn, "__module__", None) or type(fn).__module__
    return f"{module}.{getattr(fn, '__qualname__', type(fn).__qualname__)}"


def load_state(path: Path) -> dict[str, Any]:
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001
        raise SignalError(f"cannot load the ADS weights {path}: {type(exc).__name__}") from None
    if isinstance(obj, dict) and isinstance(obj.get("state_dict"), dict):
        obj = obj["state_dict"]
    if not isinstance(obj, dict):
        raise SignalError(f"{path} holds no state_dict")
    return obj


def weights_record(model: torch.nn.Module, path: PathLike | None) -> dict[str, str]:
    """Path and sha256 of the file that holds ``model``'s current weights (checked)."""
    from .artifact import file_sha256

    if path is None:
        raise SignalError(
            f"to save, give weights= (the file with the {type(model).__name__} weights)"
        )
    file = Path(path).resolve()
    if not file.is_file():
        raise SignalError(f"ADS weights file {file} is missing")
    saved, current = load_state(file), model.state_dict()
    same = saved.keys() == current.keys() and all(
        torch.equal(saved[k].cpu(), current[k].cpu()) for k in current
    )
    if not same:
        name = type(model).__name__
        raise SignalError(f"{file} does not hold the current weights of this {name}")
    return {"path": str(file), "sha256": file_sha256(file)}


def restore(model: torch.nn.Module, record: dict[str, str], path: PathLike | None) -> None:
    """Load the recorded weights file into ``model`` after checking its sha256."""
    from .artifact import file_sha256

    file = Path(path if path is not None else record["path"])
    if not file.is_file():
        raise SignalError(f"ADS weights file {file} is missing (pass weights= if it moved)")
    if file_sha256(file) != record["sha256"]:
        raise SignalError(f"{file}: sha256 differs from the saved record: other weights")
    try:
        model.load_state_dict(load_state(file))
    except RuntimeError as exc:
        first = str(exc).strip().splitlines()[0][:200] if str(exc).strip() else ""
        raise SignalError(f"{file} does not fit the {type(model).__name__}: {first}") from None


def check_saved(config: dict[str, Any], preprocess: Any, models: Sequence[Any]) -> None:
    if config.get("preprocess") != callable_name(preprocess):
        raise SignalError(
            f"saved with preprocess {config.get('preprocess')}, given {callable_name(preprocess)}"
        )
    names = [type(m).__name__ for m in models]
    if config.get("model_classes") != names:
        raise SignalError(f"saved for models {config.get('model_classes')}, given {names}")
