"""The detector zoo: autoencoders trained on nominal frames, PyOD-shaped.

``make_detector(name, **options)`` creates one of ``sae, dae, denoising, vae, cae, lstm``.
All share one API: ``fit(frames) -> self``, ``decision_function(frames)`` (per-frame
reconstruction error, paper eq. 5: the mean over C·H·W of the squared difference between the
preprocessed frame, scaled to [0, 1], and its reconstruction), ``threshold_`` (Gamma θ at
``far`` fitted on held-out validation errors, paper eq. 6) and ``predict(frames) -> 0/1``.

Layer sizes (D = C·H·W of the preprocessed frame, 3·42·48 = 6048 by default), after the
SelfOracle zoo, with widths reduced so that one frame costs at most a few MB of weights:

- ``sae``: D → 256 (ReLU) → D (sigmoid): one hidden layer.
- ``dae``: D → 256 → 128 → 64 → 32 → 64 → 128 → 256 → D (ReLU, sigmoid output).
- ``denoising``: the ``dae`` layers, trained to reconstruct clean frames from frames with
  Gaussian noise (``noise_std``, default 0.1) added.
- ``vae``: D → 256 (ReLU) → μ, log σ² (latent 16) → 256 (ReLU) → D (sigmoid); loss = eq. 5 MSE
  + ``beta``·KL/D (SelfOracle's VAE drops the KL term; set ``beta=0`` for that); scoring uses
  the mean μ (no sampling), so scores are deterministic.
- ``cae``: conv 3→32→16→8 (3×3, stride 2, ReLU), decoder mirrored with 3×3 stride-2
  transposed convs 8→16→32→3 back to the exact stage sizes, sigmoid output.
- ``lstm``: sequence autoencoder over windows of ``window`` frames (default 5): each frame
  D → 128 (ReLU), LSTM encoder (hidden 64), the last state repeated ``window`` times into an LSTM
  decoder (hidden 64), then 64 → D (sigmoid). The error of frame t is eq. 5 for the last frame of
  the window ending at t (earlier frames padded by repeating the first frame).

Training is seeded and deterministic on the CPU (Adam, shuffled mini-batches drawn from a seeded
generator), shows a tqdm bar, early-stops on held-out frames (``patience`` epochs) and restores
the best epoch. Without groups the last ``val_fraction`` of the frames (in recording order) are
held out for early stopping and calibration. With ``fit(frames, groups=tracks)`` the default
``val_split="crossfit"`` calibrates on *cross-track* errors: the tracks are dealt into
``cv_folds`` folds, a model trained on the other folds scores every frame of each fold (early
stopping on that fold), and the Gamma is fitted to these out-of-fold errors of every frame of
every track (what an unseen track looks like); fold models get the same optimiser-step budget as
the returned model, which is then trained on all frames for the folds' mean best step count.

>>> import numpy as np, torch
>>> _ = torch.set_num_threads(1)
>>> frames = np.random.default_rng(0).integers(0, 255, (200, 24, 24, 3), dtype=np.uint8)
>>> det = make_detector("sae", input_shape=(24, 24, 3), crop=(0, 0, 0, 0), resize=(12, 12),
...                     epochs=2, val_fraction=0.2, progress=False).fit(frames)
>>> det.decision_function(frames[:3]).shape, det.predict(frames[:3]).dtype
((3,), dtype('int64'))
"""

from __future__ import annotations

import copy
import hashlib
import math
import time
import warnings
from collections.abc import Sequence
from typing import Any, ClassVar, Literal

import numpy as np
import torch
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from torch import nn

from .calibration import GammaCalibration, calibrate
from .errors import CalibrationError, DetectorError
from .preprocess import Preprocessing

__all__ = [
    "DETECTORS",
    "Detector",
    "DetectorConfig",
    "DetectorMeta",
    "TrainingSummary",
    "make_detector",
]

DetectorName = Literal["sae", "dae", "denoising", "vae", "cae", "lstm"]
DETECTORS: tuple[str, ...] = ("sae", "dae", "denoising", "vae", "cae", "lstm")

_DEFAULT_HIDDEN: dict[str, tuple[int, ...]] = {
    "sae": (256,),
    "dae": (256, 128, 64, 32),
    "denoising": (256, 128, 64, 32),
    "vae": (256,),
    "cae": (32, 16, 8),
    "lstm": (128, 64),
}
_DEFAULT_LATENT = {"vae": 16}
_PREPROCESSING_KEYS = ("input_shape", "crop", "resize", "scale")


class DetectorConfig(BaseModel):
    """Architecture and training options (``hidden``: layer widths / conv channels)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: DetectorName
    hidden: tuple[int, ...] = ()
    latent: int = Field(default=16, ge=1)
    window: int = Field(default=1, ge=1)
    noise_std: float = Field(default=0.1, ge=0)
    beta: float = Field(default=1.0, ge=0)
    epochs: int = Field(default=30, ge=1)
    batch_size: int = Field(default=64, ge=1)
    lr: float = Field(default=1e-3, gt=0)
    weight_decay: float = Field(default=0.0, ge=0)
    val_fraction: float = Field(default=0.1, gt=0, lt=1)
    #: How ``fit(frames, groups=...)`` holds out validation frames: ``group_tail`` the last
    #: ``val_fraction`` of every group (e.g. track), ``group`` whole trailing groups, ``tail``
    #: the last ``val_fraction`` of the recording. Without groups all three mean ``tail``.
    #: ``blocks`` holds out every k-th block of ``val_block`` consecutive frames (k =
    #: round(1/val_fraction)), spreading validation over the whole recording. ``crossfit``
    #: (default) with groups: out-of-fold errors of every frame over ``cv_folds`` folds of whole
    #: groups (see :meth:`Detector.fit`); without groups it means ``tail``.
    val_split: Literal["crossfit", "group_tail", "group", "tail", "blocks"] = "crossfit"
    #: Folds of whole groups for ``val_split="crossfit"`` (at most the number of groups).
    cv_folds: int = Field(default=2, ge=2)
    val_block: int = Field(default=50, ge=1)
    patience: int = Field(default=5, ge=1)
    seed: int = 0
    far: float = Field(default=0.05, gt=0, lt=1)


class TrainingSummary(BaseModel):
    """What a detector was trained on and how training went."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    n_frames: int
    n_train: int
    n_val: int
    epochs_run: int
    best_epoch: int
    best_val_error: float
    train_losses: tuple[float, ...]
    val_errors: tuple[float, ...]
    seconds: float
    frames_sha256: str
    torch_version: str
    #: ``crossfit`` only: folds used, and the best epoch of each fold's model (in passes over
    #: that fold's training frames).
    cv_folds: int = 0
    fold_best_epochs: tuple[int, ...] = ()


class DetectorMeta(BaseModel):
    """Everything needed to rebuild a trained detector around its ``state_dict``."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    config: DetectorConfig
    preprocessing: Preprocessing
    training: TrainingSummary | None = None
    calibration: GammaCalibration | None = None


# --------------------------------------------------------------------------- networks


class _DenseAE(nn.Module):
    def __init__(self, dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        widths = [dim, *hidden]
        enc: list[nn.Module] = []
        for a, b in zip(widths[:-1], widths[1:]):
            enc += [nn.Linear(a, b), nn.ReLU()]
        dec: list[nn.Module] = []
        rev = widths[::-1]
        for a, b in zip(rev[:-1], rev[1:]):
            dec += [nn.Linear(a, b), nn.ReLU()]
        dec[-1] = nn.Sigmoid()
        self.encoder = nn.Sequential(*enc)
        self.decoder = nn.Sequential(*dec)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x.flatten(1))).view_as(x)


class _VAE(nn.Module):
    def __init__(self, dim: int, hidden: Sequence[int], latent: int) -> None:
        super().__init__()
        inter = hidden[0]
        self.enc = nn.Sequential(nn.Linear(dim, inter), nn.ReLU())
        self.mu = nn.Linear(inter, latent)
        self.logvar = nn.Linear(inter, latent)
        self.dec = nn.Sequential(
            nn.Linear(latent, inter), nn.ReLU(), nn.Linear(inter, dim), nn.Sigmoid()
        )

    def forward(
        self, x: torch.Tensor, noise: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.enc(x.flatten(1))
        mu, logvar = self.mu(h), self.logvar(h)
        z = mu if noise is None else mu + torch.exp(0.5 * logvar) * noise
        return self.dec(z).view_as(x), mu, logvar


class _ConvAE(nn.Module):
    """Conv encoder (3×3, stride 2) and a mirrored transposed-conv decoder.

    Each decoder stage is a 3×3 transposed convolution with stride 2 whose ``output_padding``
    restores the exact size of the matching encoder stage (odd sizes included), so the output
    has the input's shape without cropping. (Nearest upsampling + conv, the Keras idiom, costs
    about 5× more per training step on a CPU for the same receptive field.)
    """

    def __init__(self, shape: tuple[int, int, int], channels: Sequence[int]) -> None:
        super().__init__()
        c, h, w = shape
        sizes = [(h, w)]
        enc: list[nn.Module] = []
        prev = c
        for ch in channels:
            enc += [nn.Conv2d(prev, ch, 3, stride=2, padding=1), nn.ReLU()]
            h, w = (h + 1) // 2, (w + 1) // 2
            sizes.append((h, w))
            prev = ch
        self.encoder = nn.Sequential(*enc)
        outs = [*channels[::-1][1:], c]
        dec: list[nn.Module] = []
        for i, ch in enumerate(outs):
            (hi, wi), (ho, wo) = sizes[-1 - i], sizes[-2 - i]
            pad = (ho - (2 * hi - 1), wo - (2 * wi - 1))
            dec.append(nn.ConvTranspose2d(prev, ch, 3, stride=2, padding=1, output_padding=pad))
            dec.append(nn.Sigmoid() if i == len(outs) - 1 else nn.ReLU())
            prev = ch
        self.decoder = nn.Sequential(*dec)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.decoder(self.encoder(x))


class _LSTMAE(nn.Module):
    def __init__(self, dim: int, hidden: Sequence[int]) -> None:
        super().__init__()
        embed, state = hidden[0], hidden[-1]
        self.embed = nn.Sequential(nn.Linear(dim, embed), nn.ReLU())
        self.enc = nn.LSTM(embed, state, batch_first=True)
        self.dec = nn.LSTM(state, state, batch_first=True)
        self.out = nn.Sequential(nn.Linear(state, dim), nn.Sigmoid())

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # x: (B, T, D)
        _, (h, _) = self.enc(self.embed(x))
        z = h[-1].unsqueeze(1).expand(-1, x.shape[1], -1).contiguous()
        y, _ = self.dec(z)
        return self.out(y)


# --------------------------------------------------------------------------- detector


def _sha256_frames(frames: np.ndarray) -> str:
    h = hashlib.sha256()
    h.update(str(frames.shape).encode())
    h.update(np.ascontiguousarray(frames).tobytes())
    return h.hexdigest()


class Detector:
    """A trainable autoencoder anomaly detector (see the module doc for the zoo).

    Attributes after :meth:`fit`: ``net_`` (the torch module), ``threshold_`` (θ at
    ``config.far``), ``calibration_`` (:class:`GammaCalibration` of the validation errors),
    ``val_errors_`` (validation errors in recording order, for fitting an AR filter),
    ``training_`` (:class:`TrainingSummary`).
    """

    window: int = 1
    options_type: ClassVar[type[DetectorConfig]] = DetectorConfig

    def __init__(self, config: DetectorConfig, preprocessing: Preprocessing) -> None:
        self.config = config
        self.preprocessing = preprocessing
        self.name: str = config.name
        self.window = config.window if config.name == "lstm" else 1
        self.net_: nn.Module | None = None
        self.threshold_: float | None = None
        self.calibration_: GammaCalibration | None = None
        self.val_errors_: np.ndarray | None = None
        self.training_: TrainingSummary | None = None
        #: Show a tqdm bar during :meth:`fit` (unless ``fit(progress=...)`` says otherwise).
        self.progress = True

    # ------------------------------------------------------------------ building
    def build(self) -> nn.Module:
        """A freshly initialised network for this config (seeded by ``config.seed``)."""
        cfg, pre = self.config, self.preprocessing
        hidden = cfg.hidden or _DEFAULT_HIDDEN[cfg.name]
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            if cfg.name in ("sae", "dae", "denoising"):
                net: nn.Module = _DenseAE(pre.dim, hidden)
            elif cfg.name == "vae":
                net = _VAE(pre.dim, hidden, cfg.latent)
            elif cfg.name == "cae":
                net = _ConvAE(pre.output_shape, hidden)
            else:
                net = _LSTMAE(pre.dim, hidden)
        return net.eval()

    @property
    def meta(self) -> DetectorMeta:
        """Metadata (config, preprocessing, training summary, calibration)."""
        return DetectorMeta(
            config=self.config,
            preprocessing=self.preprocessing,
            training=self.training_,
            calibration=self.calibration_,
        )

    @classmethod
    def from_meta(cls, meta: DetectorMeta, state_dict: dict[str, torch.Tensor]) -> Detector:
        """Rebuild a trained detector; raises ``RuntimeError`` if the weights do not fit."""
        det = cls(meta.config, meta.preprocessing)
        net = det.build()
        net.load_state_dict(state_dict, strict=True)
        det.net_ = net.eval()
        det.training_ = meta.training
        det.calibration_ = meta.calibration
        if meta.calibration is not None:
            det.threshold_ = meta.calibration.threshold(meta.config.far)
        return det

    # ------------------------------------------------------------------ tensors
    def preprocess(self, frames: np.ndarray, chunk: int = 2048) -> torch.Tensor:
        """Preprocess ``(N, H, W, C)`` frames into ``(N, C, H', W')`` float32 in chunks."""
        arr = np.asarray(frames)
        if arr.ndim == 3:
            arr = arr[None]
        shape = tuple(self.preprocessing.input_shape)
        if arr.ndim != 4 or tuple(arr.shape[1:]) != shape:
            raise DetectorError(f"expected frames of shape (N, {shape}), got {arr.shape}")
        parts = [self.preprocessing.apply(arr[i : i + chunk]) for i in range(0, len(arr), chunk)]
        if not parts:
            return torch.empty((0, *self.preprocessing.output_shape))
        return torch.cat(parts)

    def _windows(self, x: torch.Tensor, ends: torch.Tensor) -> torch.Tensor:
        """(B, T, D) windows of flattened frames ending at indices ``ends`` (edge padded)."""
        offs = torch.arange(-self.window + 1, 1)
        idx = (ends[:, None] + offs[None, :]).clamp(min=0)
        return x.flatten(1)[idx]

    def errors_tensor(self, x: torch.Tensor) -> torch.Tensor:
        """Per-frame eq.-5 errors of preprocessed frames ``x`` (a time-ordered sequence)."""
        net = self._net()
        with torch.inference_mode():
            if self.name == "lstm":
                out = []
                for s in range(0, len(x), 1024):
                    ends = torch.arange(s, min(s + 1024, len(x)))
                    w = self._windows(x, ends)
                    out.append(((net(w)[:, -1] - w[:, -1]) ** 2).mean(1))
                return torch.cat(out) if out else torch.empty(0)
            out = []
            for s in range(0, len(x), 1024):
                xb = x[s : s + 1024]
                rec = net(xb)[0] if self.name == "vae" else net(xb)
                out.append(((rec - xb) ** 2).flatten(1).mean(1))
            return torch.cat(out) if out else torch.empty(0)

    def error_window(self, window: torch.Tensor) -> float:
        """Error of the newest frame given a ``(T, D)`` (lstm) or ``(1, C, H, W)`` input."""
        net = self._net()
        with torch.inference_mode():
            if self.name == "lstm":
                w = window.unsqueeze(0)
                return float(((net(w)[0, -1] - w[0, -1]) ** 2).mean())
            rec = net(window)[0] if self.name == "vae" else net(window)
            return float(((rec - window) ** 2).mean())

    def _net(self) -> nn.Module:
        if self.net_ is None:
            raise DetectorError(f"the {self.name} detector is not fitted: call fit(frames) first")
        return self.net_

    # ------------------------------------------------------------------ training
    def _loss(self, net: nn.Module, xb: torch.Tensor, gen: torch.Generator) -> torch.Tensor:
        cfg = self.config
        if self.name == "vae":
            noise = torch.randn(xb.shape[0], cfg.latent, generator=gen)
            rec, mu, logvar = net(xb, noise)
            mse = ((rec - xb) ** 2).flatten(1).mean(1)
            kl = -0.5 * (1 + logvar - mu**2 - logvar.exp()).sum(1)
            return (mse + cfg.beta * kl / self.preprocessing.dim).mean()
        if self.name == "denoising":
            noisy = (xb + cfg.noise_std * torch.randn(xb.shape, generator=gen)).clamp(0, 1)
            return ((net(noisy) - xb) ** 2).mean()
        if self.name == "lstm":
            return ((net(xb) - xb) ** 2).mean()
        return ((net(xb) - xb) ** 2).mean()

    def fit(
        self,
        frames: np.ndarray,
        y: object = None,
        *,
        groups: Sequence[int] | np.ndarray | None = None,
        progress: bool | None = None,
    ) -> Detector:
        """Train on nominal frames (time-ordered ``(N, H, W, C)`` uint8); returns ``self``.

        Without ``groups`` the last ``val_fraction`` of the frames are held out for early
        stopping; their errors calibrate ``threshold_`` (Gamma at ``far``) and are kept in
        ``val_errors_``. With ``groups`` (e.g. a track id per frame) and ``config.val_split``:
        ``crossfit`` (default) calibrates on the out-of-fold errors of every frame over
        ``cv_folds`` folds of whole groups (see :meth:`_fit_crossfit`; costs ``cv_folds``
        extra trainings on part of the data), the calibration that transfers to unseen tracks;
        ``group_tail`` holds out the last ``val_fraction`` of every group; ``group`` holds out
        the last ``round(val_fraction × n_groups)`` whole groups.

        Why crossfit: the error level varies strongly between stretches of a track and between
        tracks, so a calibration set made of one stretch per track (``group_tail``) or of a few
        whole tracks (``group``) misplaces θ on a new track; the out-of-fold errors cover every
        stretch of every track, each scored by a model that never saw that track.
        """
        cfg = self.config
        progress = self.progress if progress is None else progress
        arr = np.asarray(frames)
        if arr.ndim != 4:
            raise DetectorError(f"fit needs (N, H, W, C) frames, got shape {arr.shape}")
        if tuple(arr.shape[1:]) != tuple(self.preprocessing.input_shape):
            shape = tuple(int(s) for s in arr.shape[1:])
            try:
                self.preprocessing = Preprocessing.model_validate(
                    {**self.preprocessing.model_dump(), "input_shape": shape}
                )
            except ValidationError as exc:
                raise DetectorError(f"frames of shape {shape} do not fit: {exc}") from None
        n = len(arr)
        start = time.perf_counter()
        if cfg.val_split == "crossfit" and groups is not None:
            g = self._check_groups(groups, n)
            if len(dict.fromkeys(g.tolist())) >= 2:
                return self._fit_crossfit(arr, g, progress, start)
        if cfg.val_split == "blocks":
            k = max(2, int(round(1 / cfg.val_fraction)))
            block = np.arange(n) // cfg.val_block
            is_val = block % k == k // 2
            if not is_val.any() or is_val.all():
                raise DetectorError(f"val_split='blocks': {n} frames give no validation block")
            arr = np.concatenate([arr[~is_val], arr[is_val]])
            n_val = int(is_val.sum())
        elif groups is not None and cfg.val_split in ("group", "group_tail"):
            g = self._check_groups(groups, n)
            order = list(dict.fromkeys(g.tolist()))
            if cfg.val_split == "group":
                if len(order) < 2:
                    raise DetectorError("groups: need at least two groups to hold one out")
                k = min(len(order) - 1, max(1, int(round(len(order) * cfg.val_fraction))))
                is_val = np.isin(g, order[-k:])
            else:
                is_val = np.zeros(n, dtype=bool)
                for key in order:
                    idx = np.flatnonzero(g == key)
                    k = max(1, int(round(len(idx) * cfg.val_fraction)))
                    is_val[idx[-k:]] = True
            arr = np.concatenate([arr[~is_val], arr[is_val]])
            n_val = int(is_val.sum())
        else:
            if groups is not None:
                self._check_groups(groups, n)
            n_val = max(1, int(round(n * cfg.val_fraction)))
        n_train = n - n_val
        if n_train < max(2, self.window) or n_val < 1:
            raise DetectorError(f"too few frames to train and validate: {n}")
        x = self.preprocess(arr)
        x_val = x[n_train:]
        net, losses, curve, best, best_epoch = self._train(
            x[:n_train], x_val, cfg.epochs, progress, self.name
        )
        self.net_ = net
        self._calibrate(self.errors_tensor(x_val).double().numpy())
        self.training_ = TrainingSummary(
            n_frames=n,
            n_train=n_train,
            n_val=n_val,
            epochs_run=len(losses),
            best_epoch=best_epoch,
            best_val_error=best,
            train_losses=tuple(losses),
            val_errors=tuple(curve),
            seconds=time.perf_counter() - start,
            frames_sha256=_sha256_frames(arr),
            torch_version=torch.__version__,
        )
        return self

    @staticmethod
    def _check_groups(groups: Sequence[int] | np.ndarray, n: int) -> np.ndarray:
        g = np.asarray(groups)
        if g.shape != (n,):
            raise DetectorError(f"groups must have one entry per frame ({n}), got {g.shape}")
        return g

    def _fit_crossfit(
        self, arr: np.ndarray, g: np.ndarray, progress: bool, start: float
    ) -> Detector:
        """``val_split="crossfit"``: calibrate on out-of-fold errors of whole groups.

        Groups are dealt round-robin (in recording order) into ``k = min(cv_folds, n_groups)``
        folds. For each fold a model trained on the other folds early-stops on the fold and
        scores all of its frames; the Gamma is fitted to the pooled out-of-fold errors (every
        frame of every group, each scored by a model that never saw its group). The returned
        model is trained on all frames for the mean best epoch count of the fold models.

        Fold models get the final model's optimiser-step budget: ``epochs`` (and ``patience``)
        count passes over all ``n`` frames, i.e. ``epochs · n / n_fold`` passes over a fold's
        ``n_fold`` training frames, and a fold's best epoch converts back the same way. With a
        fixed epoch count a fold model (half the frames for two folds) would take half the
        steps; short of convergence its errors are then higher than the deployed model's and θ
        too high (measured: held-out FPR ≈ 0 at FAR 0.05 on testbed tracks).
        """
        cfg = self.config
        n = len(arr)
        order = list(dict.fromkeys(g.tolist()))
        k = min(cfg.cv_folds, len(order))
        fold_of = {key: i % k for i, key in enumerate(order)}
        fold = np.array([fold_of[v] for v in g.tolist()])
        x = self.preprocess(arr)
        oof = np.empty(n, dtype=np.float64)
        best_epochs: list[int] = []
        best_steps: list[float] = []  # best epoch of each fold, in passes over all n frames
        bests: list[float] = []
        curves: list[list[float]] = []
        for f in range(k):
            held = torch.from_numpy(fold == f)
            if int((~held).sum()) < max(2, self.window):
                raise DetectorError(f"crossfit: fold {f} leaves too few training frames")
            x_val = x[held]
            # the same optimiser-step budget as the final model: its passes over all n frames
            # are worth n / n_fit passes over this fold's n_fit training frames
            ratio = n / int((~held).sum())
            net, _, curve, best, best_epoch = self._train(
                x[~held],
                x_val,
                max(1, round(cfg.epochs * ratio)),
                progress,
                f"{self.name} fold {f + 1}/{k}",
                patience=max(1, math.ceil(cfg.patience * ratio)),
            )
            self.net_ = net
            oof[fold == f] = self.errors_tensor(x_val).double().numpy()
            best_epochs.append(best_epoch)
            best_steps.append(best_epoch / ratio)
            bests.append(best)
            curves.append(curve)
        epochs = max(1, int(round(float(np.mean(best_steps)))))
        net, losses, _, _, _ = self._train(x, None, epochs, progress, f"{self.name} all")
        self.net_ = net
        self._calibrate(oof)
        m = min(len(c) for c in curves)
        self.training_ = TrainingSummary(
            n_frames=n,
            n_train=n,
            n_val=n,
            epochs_run=len(losses),
            best_epoch=epochs,
            best_val_error=float(np.mean(bests)),
            train_losses=tuple(losses),
            val_errors=tuple(float(np.mean([c[i] for c in curves])) for i in range(m)),
            seconds=time.perf_counter() - start,
            frames_sha256=_sha256_frames(arr),
            torch_version=torch.__version__,
            cv_folds=k,
            fold_best_epochs=tuple(best_epochs),
        )
        return self

    def _calibrate(self, errs: np.ndarray) -> None:
        cfg = self.config
        self.val_errors_ = errs
        try:
            self.calibration_ = calibrate(errs, far=cfg.far)
            self.threshold_ = self.calibration_.threshold(cfg.far)
        except CalibrationError as exc:  # e.g. too few validation frames: no threshold_
            warnings.warn(f"{self.name}: no threshold calibrated: {exc}", stacklevel=3)
            self.calibration_, self.threshold_ = None, None

    def _train(
        self,
        x_train: torch.Tensor,
        x_val: torch.Tensor | None,
        epochs: int,
        progress: bool,
        desc: str,
        patience: int | None = None,
    ) -> tuple[nn.Module, list[float], list[float], float, int]:
        """Train a fresh net; early-stop on ``x_val`` (None: run all ``epochs``).

        Returns the net (best epoch restored), train losses, validation curve, best validation
        error and best epoch.
        """
        from tqdm.auto import tqdm

        cfg = self.config
        n_train = len(x_train)
        gen = torch.Generator().manual_seed(cfg.seed)
        net = self.build().train()
        opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
        if self.name == "lstm":
            sample_ids = torch.arange(self.window - 1, n_train)
            if len(sample_ids) == 0:
                sample_ids = torch.arange(n_train)
        else:
            sample_ids = torch.arange(n_train)
        best, best_state, best_epoch, bad = math.inf, None, 0, 0
        train_losses: list[float] = []
        val_errors: list[float] = []
        bar = tqdm(range(epochs), desc=f"train {desc}", disable=not progress, unit="ep")
        for epoch in bar:
            net.train()
            perm = sample_ids[torch.randperm(len(sample_ids), generator=gen)]
            total, count = 0.0, 0
            for s in range(0, len(perm), cfg.batch_size):
                ids = perm[s : s + cfg.batch_size]
                xb = self._windows(x_train, ids) if self.name == "lstm" else x_train[ids]
                loss = self._loss(net, xb, gen)
                opt.zero_grad(set_to_none=True)
                loss.backward()
                opt.step()
                total += float(loss.detach()) * len(ids)
                count += len(ids)
            train_losses.append(total / max(count, 1))
            net.eval()
            if x_val is None:
                bar.set_postfix(loss=f"{train_losses[-1]:.5f}")
                best_epoch = epoch + 1
                continue
            self.net_ = net
            val = float(self.errors_tensor(x_val).mean())
            val_errors.append(val)
            bar.set_postfix(loss=f"{train_losses[-1]:.5f}", val=f"{val:.5f}")
            if val < best - 1e-12:
                best, best_epoch, bad = val, epoch + 1, 0
                best_state = copy.deepcopy(net.state_dict())
            else:
                bad += 1
                if bad >= (cfg.patience if patience is None else patience):
                    break
        bar.close()
        if best_state is not None:
            net.load_state_dict(best_state)
        return net.eval(), train_losses, val_errors, best, best_epoch

    # ------------------------------------------------------------------ scoring
    def decision_function(self, frames: np.ndarray) -> np.ndarray:
        """Per-frame reconstruction error (eq. 5), float64, higher = more anomalous.

        Frames are treated as one time-ordered sequence (this matters for ``lstm`` only).
        """
        return self.errors_tensor(self.preprocess(frames)).double().numpy()

    def predict(self, frames: np.ndarray) -> np.ndarray:
        """1 where the error exceeds ``threshold_`` (θ at ``config.far``), else 0."""
        if self.threshold_ is None:
            raise DetectorError("no threshold: fit on enough frames or set threshold_")
        return (self.decision_function(frames) > self.threshold_).astype(np.int64)

    def __repr__(self) -> str:
        fitted = "fitted" if self.net_ is not None else "unfitted"
        return f"<Detector {self.name} {fitted} input={self.preprocessing.output_shape}>"


def make_detector(name: str, *, progress: bool | None = None, **options: Any) -> Detector:
    """Create a detector by name (``sae, dae, denoising, vae, cae, lstm``).

    Options: preprocessing (``input_shape``, ``crop``, ``resize``, ``scale``) and
    :class:`DetectorConfig` fields (``hidden``, ``latent``, ``window``, ``noise_std``, ``beta``,
    ``epochs``, ``batch_size``, ``lr``, ``val_fraction``, ``patience``, ``seed``, ``far``).
    ``progress=False`` hides the training bar.

    >>> make_detector("vae", latent=8).config.latent
    8
    >>> make_detector("nope")  # doctest: +IGNORE_EXCEPTION_DETAIL
    Traceback (most recent call last):
    ...
    DetectorError: unknown detector 'nope'; known: sae, dae, denoising, vae, cae, lstm
    """
    if name not in DETECTORS:
        raise DetectorError(f"unknown detector {name!r}; known: {', '.join(DETECTORS)}")
    pre_opts = {k: options.pop(k) for k in _PREPROCESSING_KEYS if k in options}
    if name == "lstm":
        options.setdefault("window", 5)
    if name == "vae":
        options.setdefault("latent", _DEFAULT_LATENT["vae"])
    try:
        pre = Preprocessing(**pre_opts)
        cfg = DetectorConfig(name=name, **options)  # type: ignore[arg-type]
    except ValidationError as exc:
        raise DetectorError(f"bad options for detector {name!r}: {exc}") from None
    det = Detector(cfg, pre)
    if progress is not None:
        det.progress = progress
    return det
