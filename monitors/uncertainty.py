"""ADS-uncertainty signals after Grewal, Tonella & Stocco (ICST 2024): the spread of the ADS's
own steering under MC-dropout, or across a deep ensemble, on the frame the ADS sees.

- :class:`MCDropout`: ``passes`` (T) stochastic forward passes of one torch ADS, batched into one
  forward of T copies of the preprocessed frame (for an ``nn.Sequential`` ADS only from its
  first dropout on: the layers before it are deterministic, so they run once on the frame and
  their output is copied T times, the same numbers at a fraction of the cost; DAVE-2's
  convolutions all come before its dropout), with *only* the dropout modules in train mode
  (everything else in eval mode; every module's mode is restored afterwards, so the ADS can
  share the module). The score is the standard deviation (population, ddof 0; or the variance,
  ``statistic="var"``) of the T steering outputs (``output_index`` of the flattened output,
  unclamped). The dropout masks come from the stage's own seeded generator state, so a stage
  is deterministic under its ``seed`` (``reset`` restarts the stream) and never moves torch's
  global RNG. A model without ``nn.Dropout``-family modules (or whose dropout all has ``p = 0``)
  is refused at construction with :class:`SignalError` naming its class: functional
  ``F.dropout`` and RNN ``dropout=`` are not seen.
- :class:`DeepEnsemble`: the same spread across k ≥ 2 models (e.g. one architecture trained with
  k seeds), each in eval mode; zero when the members are copies.

``preprocess`` maps the raw frame to one model input without the batch axis (e.g.
``deepguard.testbed.models.preprocess``; for Chauffeur, a frame sequence ``(T, C, H, W)``).
``weights=`` names the ADS weights file(s) (a ``state_dict`` or a testbed checkpoint with a
``state_dict`` key): ``save`` records path and sha256 only, and ``load`` reloads the module's
weights from that file after checking the sha256. Wrap a stage in
:class:`~deepguard.monitors.signals.SignalMonitor` for verdicts.

>>> import numpy as np, torch
>>> net = torch.nn.Sequential(torch.nn.Flatten(), torch.nn.Linear(12, 8), torch.nn.Dropout(0.5),
...                           torch.nn.Linear(8, 1))
>>> mc = MCDropout(net, lambda f: np.asarray(f, np.float32) / 255, passes=8, seed=1)
>>> frame = np.full((2, 2, 3), 100, np.uint8)
>>> a = mc.update(frame); mc.reset()
>>> a == mc.update(frame) and a > 0
True
>>> MCDropout(torch.nn.Linear(2, 1), lambda f: f)  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
...
deepguard.monitors.errors.SignalError: Linear has no dropout layer: ...
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any, Literal

import numpy as np
import torch

from .ads_weights import PathLike, callable_name, check_saved, restore, weights_record
from .errors import SignalError, SignalInputError

__all__ = ["DROPOUT_TYPES", "DeepEnsemble", "MCDropout"]

#: The dropout modules MC-dropout switches to train mode.
DROPOUT_TYPES: tuple[type[torch.nn.Module], ...] = (
    torch.nn.Dropout,
    torch.nn.Dropout1d,
    torch.nn.Dropout2d,
    torch.nn.Dropout3d,
    torch.nn.AlphaDropout,
    torch.nn.FeatureAlphaDropout,
)
Statistic = Literal["std", "var"]


def _check_options(statistic: str, output_index: int) -> None:
    if statistic not in ("std", "var"):
        raise SignalError(f"statistic must be 'std' or 'var', got {statistic!r}")
    if isinstance(output_index, bool) or not isinstance(output_index, int) or output_index < 0:
        raise SignalError(f"output_index must be an integer ≥ 0, got {output_index!r}")


def _check_module(model: Any) -> torch.nn.Module:
    if not isinstance(model, torch.nn.Module):
        raise SignalError(f"the ADS must be a torch.nn.Module, got {type(model).__name__}")
    return model


class _Modes:
    """Sets every module of ``models`` to eval mode but ``train`` (which go to train mode) for
    a forward, and restores each module's own flag afterwards. The flags are written directly
    (a module's ``train()`` override is not called), for the modules the model had when the
    stage was built: walking and re-setting through ``Module.__setattr__`` cost ~0.3 ms a
    step."""

    def __init__(self, models: Sequence[torch.nn.Module], train: Sequence[torch.nn.Module] = ()):
        self.modules = [m for model in models for m in model.modules()]
        keep = {id(m) for m in train}
        self.targets = [id(m) in keep for m in self.modules]
        self._changed: list[tuple[torch.nn.Module, bool]] = []

    def __enter__(self) -> None:
        changed = self._changed
        for m, target in zip(self.modules, self.targets):
            if m.training is not target:
                changed.append((m, m.training))
                object.__setattr__(m, "training", target)

    def __exit__(self, *exc: object) -> None:
        for m, flag in self._changed:
            object.__setattr__(m, "training", flag)
        self._changed.clear()


def _first_parameter(model: torch.nn.Module) -> torch.Tensor | None:
    return next(model.parameters(), None)


def _device(param: torch.Tensor | None) -> torch.device:
    """The device of a module, read from its first parameter (kept across ``.to()``)."""
    return param.device if param is not None else torch.device("cpu")


def _input(preprocess: Callable[[Any], Any], frame: Any) -> torch.Tensor:
    try:
        x = preprocess(frame)
    except Exception as exc:  # noqa: BLE001 - any frame may be stepped
        why = f"{type(exc).__name__}: {exc}"
        raise SignalInputError(f"cannot preprocess the frame: {why}") from None
    try:
        x = torch.as_tensor(np.ascontiguousarray(x) if isinstance(x, np.ndarray) else x)
        x = x.to(torch.float32)
    except Exception as exc:  # noqa: BLE001
        why = f"{type(exc).__name__}: {exc}"
        raise SignalInputError(f"the preprocessed frame is not a tensor: {why}") from None
    if not bool(torch.isfinite(x).all()):
        raise SignalInputError("the preprocessed frame has NaN or infinite values")
    return x


def _spread(outputs: torch.Tensor, n: int, index: int, statistic: Statistic) -> float:
    """std or variance of output ``index`` over the ``n`` rows (shifted: copies give 0.0)."""
    flat = outputs.reshape(n, -1)
    if index >= flat.shape[1]:
        raise SignalError(f"output_index {index} but the model gives {flat.shape[1]} outputs")
    y = flat[:, index].double()
    if not bool(torch.isfinite(y).all()):
        raise SignalInputError("the model's steering output is not finite")
    d = y - y[0]
    var = float(((d - d.mean()) ** 2).mean())
    return math.sqrt(var) if statistic == "std" else var


def _split_at_dropout(
    model: torch.nn.Module, dropouts: Sequence[torch.nn.Module]
) -> tuple[torch.nn.Sequential | None, torch.nn.Sequential | None]:
    """An ``nn.Sequential`` ADS cut before its first layer that is or holds a dropout module:
    (the layers before, the layers from there on); ``(None, None)`` for another model or a
    dropout first."""
    if not isinstance(model, torch.nn.Sequential):
        return None, None
    ids = {id(m) for m in dropouts}
    layers = list(model)
    for i, layer in enumerate(layers):
        if any(id(m) in ids for m in layer.modules()):
            if i == 0:
                return None, None
            return torch.nn.Sequential(*layers[:i]), torch.nn.Sequential(*layers[i:])
    return None, None  # pragma: no cover - a dropout is always found (checked by the caller)


class MCDropout:
    """MC-dropout spread of one ADS (module doc)."""

    kind = "mc_dropout"

    def __init__(
        self,
        model: torch.nn.Module,
        preprocess: Callable[[Any], Any],
        *,
        passes: int = 20,
        seed: int = 0,
        statistic: Statistic = "std",
        output_index: int = 0,
        weights: PathLike | None = None,
    ) -> None:
        self.model = _check_module(model)
        name = type(model).__name__
        self._dropouts = [m for m in model.modules() if isinstance(m, DROPOUT_TYPES)]
        if not self._dropouts:
            raise SignalError(
                f"{name} has no dropout layer: MC-dropout needs torch.nn.Dropout (or Dropout1d/"
                "2d/3d, AlphaDropout, FeatureAlphaDropout) modules; use DeepEnsemble for it"
            )
        if all(m.p == 0 for m in self._dropouts):
            raise SignalError(f"{name}: every dropout layer has p = 0, so MC-dropout is constant")
        if isinstance(passes, bool) or not isinstance(passes, int) or passes < 2:
            raise SignalError(f"passes must be an integer ≥ 2, got {passes!r}")
        if isinstance(seed, bool) or not isinstance(seed, int):
            raise SignalError(f"seed must be an integer, got {seed!r}")
        _check_options(statistic, output_index)
        self.preprocess, self.passes, self.seed = preprocess, passes, seed
        self.statistic, self.output_index = statistic, output_index
        self.weights = weights
        self.raw = math.nan
        #: Mean steering of the last T passes.
        self.prediction = math.nan
        self._states: dict[str, torch.Tensor] = {}
        self._modes = _Modes([model], self._dropouts)
        self._param = _first_parameter(model)
        self._prefix, self._suffix = _split_at_dropout(model, self._dropouts)

    @property
    def shared_layers(self) -> int:
        """How many leading layers of the ADS run once per frame, not T times (0: the whole
        model runs on the T copies; see the module doc).

        >>> net = torch.nn.Sequential(torch.nn.Linear(4, 4), torch.nn.ReLU(),
        ...                           torch.nn.Dropout(0.5), torch.nn.Linear(4, 1))
        >>> MCDropout(net, lambda f: f).shared_layers
        2
        """
        return len(self._prefix) if self._prefix is not None else 0

    def reset(self) -> None:
        """Start a new run: the dropout masks restart from ``seed``."""
        self._states.clear()
        self.raw = self.prediction = math.nan

    @contextmanager
    def _rng(self, device: torch.device) -> Iterator:
        """Torch's RNG of ``device`` set to this stage's stream; the global state restored."""
        key, cuda = str(device), device.type == "cuda"
        index = 0
        if cuda:
            index = device.index if device.index is not None else torch.cuda.current_device()
        if key not in self._states:
            self._states[key] = torch.Generator(device=device).manual_seed(self.seed).get_state()
        with torch.random.fork_rng(devices=[index] if cuda else []):
            if cuda:
                torch.cuda.set_rng_state(self._states[key], index)
            else:
                torch.set_rng_state(self._states[key])
            yield
            self._states[key] = torch.cuda.get_rng_state(index) if cuda else torch.get_rng_state()

    def update(self, frame: Any) -> float:
        """Spread of the steering over T passes on ``frame``."""
        x = _input(self.preprocess, frame)
        device = _device(self._param)
        with self._rng(device), self._modes, torch.inference_mode():
            if self._prefix is None:
                batch = x.unsqueeze(0).expand(self.passes, *x.shape).contiguous().to(device)
                out = self.model(batch)
            else:
                shared = self._prefix(x.unsqueeze(0).to(device))
                batch = shared.expand(self.passes, *shared.shape[1:]).contiguous()
                out = self._suffix(batch)
        self.raw = _spread(out, self.passes, self.output_index, self.statistic)
        self.prediction = float(out.reshape(self.passes, -1)[:, self.output_index].mean())
        return self.raw

    def config(self) -> dict[str, Any]:
        """Parameters and the ADS weights' path and sha256 (needs ``weights=``)."""
        return {
            "passes": self.passes,
            "seed": self.seed,
            "statistic": self.statistic,
            "output_index": self.output_index,
            "preprocess": callable_name(self.preprocess),
            "model_classes": [type(self.model).__name__],
            "weights": [weights_record(self.model, self.weights)],
        }

    @classmethod
    def from_config(
        cls,
        config: dict[str, Any],
        *,
        model: torch.nn.Module,
        preprocess: Callable[[Any], Any],
        weights: PathLike | None = None,
    ) -> MCDropout:
        """Rebuild a saved stage on ``model`` (its weights reloaded from the recorded file)."""
        check_saved(config, preprocess, [model])
        restore(_check_module(model), config["weights"][0], weights)
        path = weights if weights is not None else config["weights"][0]["path"]
        keys = ("passes", "seed", "statistic", "output_index")
        return cls(model, preprocess, weights=path, **{k: config[k] for k in keys})


class DeepEnsemble:
    """Spread of the steering across k ≥ 2 models (module doc)."""

    kind = "ensemble"

    def __init__(
        self,
        models: Sequence[torch.nn.Module],
        preprocess: Callable[[Any], Any],
        *,
        statistic: Statistic = "std",
        output_index: int = 0,
        weights: Sequence[PathLike] | None = None,
    ) -> None:
        self.models = [_check_module(m) for m in models]
        if len(self.models) < 2:
            raise SignalError(f"an ensemble needs at least 2 models, got {len(self.models)}")
        if weights is not None and len(weights) != len(self.models):
            raise SignalError(f"{len(self.models)} models but {len(weights)} weights files")
        _check_options(statistic, output_index)
        self.preprocess, self.statistic, self.output_index = preprocess, statistic, output_index
        self.weights = list(weights) if weights is not None else None
        self.raw = math.nan
        #: Mean steering of the members on the last frame.
        self.prediction = math.nan
        self._modes = _Modes(self.models)
        self._members = [(m, _first_parameter(m)) for m in self.models]

    def reset(self) -> None:
        """Start a new run (the members are stateless)."""
        self.raw = self.prediction = math.nan

    def update(self, frame: Any) -> float:
        """Spread of the members' steering on ``frame``."""
        x = _input(self.preprocess, frame).unsqueeze(0)
        with self._modes, torch.inference_mode():
            outs = [m(x.to(_device(p))).reshape(1, -1).cpu() for m, p in self._members]
        out = torch.cat(outs)
        self.raw = _spread(out, len(self.models), self.output_index, self.statistic)
        self.prediction = float(out[:, self.output_index].mean())
        return self.raw

    def config(self) -> dict[str, Any]:
        """Parameters and every member's weights path and sha256 (needs ``weights=``)."""
        paths = self.weights or [None] * len(self.models)
        return {
            "statistic": self.statistic,
            "output_index": self.output_index,
            "preprocess": callable_name(self.preprocess),
            "model_classes": [type(m).__name__ for m in self.models],
            "weights": [weights_record(m, p) for m, p in zip(self.models, paths)],
        }

    @classmethod
    def from_config(
        cls,
        config: dict[str, Any],
        *,
        models: Sequence[torch.nn.Module],
        preprocess: Callable[[Any], Any],
        weights: Sequence[PathLike] | None = None,
    ) -> DeepEnsemble:
        """Rebuild a saved ensemble on ``models`` (weights reloaded from the recorded files)."""
        records = config["weights"]
        check_saved(config, preprocess, models)
        paths = list(weights) if weights is not None else [r["path"] for r in records]
        if len(paths) != len(records):
            raise SignalError(f"saved with {len(records)} weights files, given {len(paths)}")
        for model, record, path in zip(models, records, paths):
            restore(_check_module(model), record, path)
        keys = ("statistic", "output_index")
        return cls(models, preprocess, weights=paths, **{k: config[k] for k in keys})
