"""How :meth:`Detector.fit` divides the frames: validation hold-outs and cross-fitting folds.

Pure numpy, no torch. ``groups`` holds one id per frame (e.g. the track it was recorded on), in
recording order.

>>> cfg = DetectorConfig(name="sae", val_split="group", val_fraction=0.4)
>>> validation_mask(cfg, 6, np.array([1, 1, 2, 2, 3, 3])).tolist()
[False, False, False, False, True, True]
>>> crossfit_folds(np.array([5, 5, 8, 9, 9]), cv_folds=2)
(array([0, 0, 1, 0, 0]), 2)
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence

import numpy as np

from ..errors import DetectorError
from .config import DetectorConfig

__all__ = ["check_groups", "crossfit_folds", "frames_sha256", "n_distinct", "validation_mask"]


def check_groups(groups: Sequence[int] | np.ndarray, n: int) -> np.ndarray:
    """``groups`` as an array with one entry per frame; ``DetectorError`` otherwise."""
    g = np.asarray(groups)
    if g.shape != (n,):
        raise DetectorError(f"groups must have one entry per frame ({n}), got {g.shape}")
    return g


def n_distinct(groups: np.ndarray) -> int:
    """How many different groups there are."""
    return len(dict.fromkeys(groups.tolist()))


def validation_mask(
    cfg: DetectorConfig, n: int, groups: Sequence[int] | np.ndarray | None
) -> np.ndarray | None:
    """Which of ``n`` frames a hold-out split validates on; ``None`` for the recording's tail
    (the last ``round(n · val_fraction)`` frames, at least one).

    ``blocks``: every k-th block of ``val_block`` frames (k = round(1/val_fraction), at least
    2). ``group``: the last ``round(val_fraction · n_groups)`` whole groups (at least one, at
    most all but one). ``group_tail``: the last ``val_fraction`` of every group. Without
    groups, ``group``, ``group_tail`` and ``crossfit`` mean the tail.
    """
    if cfg.val_split == "blocks":
        k = max(2, int(round(1 / cfg.val_fraction)))
        block = np.arange(n) // cfg.val_block
        is_val = block % k == k // 2
        if not is_val.any() or is_val.all():
            raise DetectorError(f"val_split='blocks': {n} frames give no validation block")
        return is_val
    if groups is None:
        return None
    g = check_groups(groups, n)
    if cfg.val_split not in ("group", "group_tail"):
        return None
    order = list(dict.fromkeys(g.tolist()))
    if cfg.val_split == "group":
        if len(order) < 2:
            raise DetectorError("groups: need at least two groups to hold one out")
        k = min(len(order) - 1, max(1, int(round(len(order) * cfg.val_fraction))))
        return np.isin(g, order[-k:])
    is_val = np.zeros(n, dtype=bool)
    for key in order:
        idx = np.flatnonzero(g == key)
        k = max(1, int(round(len(idx) * cfg.val_fraction)))
        is_val[idx[-k:]] = True
    return is_val


def crossfit_folds(groups: np.ndarray, cv_folds: int) -> tuple[np.ndarray, int]:
    """The fold of every frame and the number of folds ``k = min(cv_folds, n_groups)``: whole
    groups are dealt round-robin, in recording order, into the folds."""
    order = list(dict.fromkeys(groups.tolist()))
    k = min(cv_folds, len(order))
    fold_of = {key: i % k for i, key in enumerate(order)}
    return np.array([fold_of[v] for v in groups.tolist()]), k


def frames_sha256(frames: np.ndarray) -> str:
    """sha256 of a frame array's shape and bytes (recorded in the training summary)."""
    h = hashlib.sha256()
    h.update(str(frames.shape).encode())
    h.update(np.ascontiguousarray(frames).tobytes())
    return h.hexdigest()
