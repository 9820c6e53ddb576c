"""The training loop every detector shares: seeded Adam over shuffled mini-batches, early
stopping on held-out frames, the best epoch restored; and cross-fitting
(``val_split="crossfit"``), one such model per fold of whole groups (:func:`out_of_fold_errors`).

The architecture supplies the pieces through :class:`~deepguard.monitors.Detector`'s hooks
(``build``, ``training_ids``, ``training_batch``, ``training_loss`` and ``errors_of``); one
``torch.Generator`` seeded with ``config.seed`` draws, in this order, each epoch's permutation and
then, batch after batch, whatever noise the loss needs.

>>> import torch
>>> stop = EarlyStopping(patience=2)
>>> net = torch.nn.Linear(1, 1)
>>> [stop.update(v, epoch, net) for epoch, v in enumerate([3.0, 2.0, 2.5, 2.4])]
[False, False, False, True]
>>> stop.best, stop.best_epoch
(2.0, 2)
"""

from __future__ import annotations

import copy
import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
import torch
from torch import nn

from ..errors import DetectorError

if TYPE_CHECKING:  # pragma: no cover
    from .base import Detector

__all__ = [
    "EarlyStopping",
    "FoldResult",
    "TrainResult",
    "out_of_fold_errors",
    "train_fold",
    "train_network",
]


class TrainResult(NamedTuple):
    """What :func:`train_network` returns."""

    net: nn.Module
    train_losses: list[float]
    val_errors: list[float]
    best_val_error: float
    best_epoch: int


class EarlyStopping:
    """Tracks the best validation error; ``update`` says when ``patience`` epochs in a row
    brought no improvement (by more than 1e-12) and keeps a copy of the best weights."""

    def __init__(self, patience: int) -> None:
        self.patience = int(patience)
        self.reset()

    def reset(self) -> None:
        """Forget the best epoch."""
        self.best = math.inf
        self.best_epoch = 0
        self.best_state: dict[str, torch.Tensor] | None = None
        self._bad = 0

    def update(self, val_error: float, epoch: int, net: nn.Module) -> bool:
        """Record epoch ``epoch`` (0-based); True when training should stop."""
        if val_error < self.best - 1e-12:
            self.best, self.best_epoch, self._bad = val_error, epoch + 1, 0
            self.best_state = copy.deepcopy(net.state_dict())
            return False
        self._bad += 1
        return self._bad >= self.patience

    def restore(self, net: nn.Module) -> None:
        """Load the best weights seen into ``net`` (nothing if no epoch was validated)."""
        if self.best_state is not None:
            net.load_state_dict(self.best_state)


def _train_epoch(
    det: Detector,
    net: nn.Module,
    opt: torch.optim.Optimizer,
    x_train: torch.Tensor,
    sample_ids: torch.Tensor,
    gen: torch.Generator,
) -> float:
    """One pass over the shuffled samples; returns the mean training loss."""
    batch_size = det.config.batch_size
    net.train()
    perm = sample_ids[torch.randperm(len(sample_ids), generator=gen)]
    total, count = 0.0, 0
    for s in range(0, len(perm), batch_size):
        ids = perm[s : s + batch_size]
        loss = det.training_loss(net, det.training_batch(x_train, ids), gen)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        total += float(loss.detach()) * len(ids)
        count += len(ids)
    net.eval()
    return total / max(count, 1)


def train_network(
    det: Detector,
    x_train: torch.Tensor,
    x_val: torch.Tensor | None,
    epochs: int,
    *,
    progress: bool,
    desc: str,
    patience: int | None = None,
) -> TrainResult:
    """Train a fresh ``det.build()`` net on preprocessed ``x_train``; early-stop on the mean
    error of ``x_val`` (``None``: run all ``epochs``, the last one counts as best)."""
    from tqdm.auto import tqdm

    cfg = det.config
    gen = torch.Generator().manual_seed(cfg.seed)
    net = det.build().train()
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    sample_ids = det.training_ids(len(x_train))
    stop = EarlyStopping(cfg.patience if patience is None else patience)
    train_losses: list[float] = []
    val_errors: list[float] = []
    bar = tqdm(range(epochs), desc=f"train {desc}", disable=not progress, unit="ep")
    for epoch in bar:
        train_losses.append(_train_epoch(det, net, opt, x_train, sample_ids, gen))
        if x_val is None:
            bar.set_postfix(loss=f"{train_losses[-1]:.5f}")
            stop.best_epoch = epoch + 1
            continue
        val = float(det.errors_of(net, x_val).mean())
        val_errors.append(val)
        bar.set_postfix(loss=f"{train_losses[-1]:.5f}", val=f"{val:.5f}")
        if stop.update(val, epoch, net):
            break
    bar.close()
    stop.restore(net)
    return TrainResult(net.eval(), train_losses, val_errors, stop.best, stop.best_epoch)


class FoldResult(NamedTuple):
    """One cross-fitting fold: its out-of-fold errors and how its model trained."""

    errors: np.ndarray
    #: best epoch in passes over the fold model's training frames
    best_epoch: int
    #: the same in passes over all frames (the final model's epoch unit)
    best_passes: float
    best_val_error: float
    val_curve: list[float]


def train_fold(
    det: Detector, x: torch.Tensor, is_held: np.ndarray, f: int, k: int, progress: bool
) -> FoldResult:
    """Train on the frames outside fold ``f`` (of ``k``), early-stopping on the fold."""
    held = torch.from_numpy(is_held)
    n_fit = int((~held).sum())
    if n_fit < max(2, det.window):
        raise DetectorError(f"crossfit: fold {f} leaves too few training frames")
    x_val = x[held]
    # the same optimiser-step budget as the final model: its passes over all n frames
    # are worth n / n_fit passes over this fold's n_fit training frames
    ratio = len(x) / n_fit
    res = train_network(
        det,
        x[~held],
        x_val,
        max(1, round(det.config.epochs * ratio)),
        progress=progress,
        desc=f"{det.name} fold {f + 1}/{k}",
        patience=max(1, math.ceil(det.config.patience * ratio)),
    )
    return FoldResult(
        errors=det.errors_of(res.net, x_val).double().numpy(),
        best_epoch=res.best_epoch,
        best_passes=res.best_epoch / ratio,
        best_val_error=res.best_val_error,
        val_curve=res.val_errors,
    )


def out_of_fold_errors(
    det: Detector, x: torch.Tensor, fold: np.ndarray, k: int, *, progress: bool
) -> tuple[np.ndarray, list[FoldResult]]:
    """Train one model per fold (:func:`train_fold`); every frame's error from the model that
    did not train on its fold, in recording order, and the folds' results."""
    oof = np.empty(len(x), dtype=np.float64)
    folds: list[FoldResult] = []
    for f in range(k):
        folds.append(train_fold(det, x, fold == f, f, k, progress))
        oof[fold == f] = folds[-1].errors
    return oof, folds
