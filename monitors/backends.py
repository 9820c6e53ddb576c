"""Scoring backends of a :class:`~deepguard.monitors.Monitor`: who computes a frame's eq.-5 error.

========================  =====================================================================
``torch`` (default)       the detector's own torch network, float32: the reference
``onnx``                  the same network and preprocessing exported to ONNX and run by ONNX
                          Runtime, float32 (equal errors up to float rounding; no Python
                          between the raw frame and its error)
``onnx-int8``             as ``onnx`` with the weights of the large dense and convolutional
                          layers quantized to 8 bits (ONNX Runtime dynamic quantization,
                          unsigned weights): a quarter of the bytes read per frame
========================  =====================================================================

The backend changes who scores, never what is scored against: the saved artifact keeps the
float32 weights (and their sha256), the score filter and the cut points; an ONNX backend is
derived from those verified weights when the monitor is built or loaded, so the integrity check
of :mod:`deepguard.monitors.artifact` covers it. The cut points were calibrated on the float32
errors: how far the int8 errors move the verdicts is measured (``benchmarks/eval_backends.py``,
docs/monitors.md), not assumed. Window detectors (``lstm``) score with ``torch`` only.

ONNX Runtime is an optional dependency: ``pip install -e ".[onnx]"`` (``onnx`` and
``onnxruntime``). Why these three, and what else was measured (torch's own int8 dynamic
quantization, numpy), is in docs/monitors.md §"Scoring backends".

>>> import numpy as np
>>> from deepguard.monitors import make_detector
>>> det = make_detector("sae", input_shape=(8, 8, 3), crop=(0, 0, 0, 0), resize=None)
>>> det.net_ = det.build()
>>> scorer = make_scorer(det, "torch")
>>> frame = np.zeros((8, 8, 3), np.uint8)
>>> scorer.error(frame) == float(det.decision_function(frame[None])[0])
True
>>> make_scorer(det, "tensorrt")  # doctest: +IGNORE_EXCEPTION_DETAIL
Traceback (most recent call last):
...
deepguard.monitors.errors.DetectorError: unknown scoring backend 'tensorrt'; ...
"""

from __future__ import annotations

import io
import logging
import tempfile
import warnings
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol, get_args

import numpy as np
import torch
from torch import nn

from .errors import DetectorError

if TYPE_CHECKING:  # pragma: no cover
    from .detectors import Detector

__all__ = ["BACKENDS", "BackendName", "FrameScorer", "make_scorer", "onnx_available"]

BackendName = Literal["torch", "onnx", "onnx-int8"]
#: Every scoring backend, the reference first.
BACKENDS: tuple[str, ...] = get_args(BackendName)
#: The extra that installs ONNX Runtime.
ONNX_HINT = 'the onnx backends need onnx and onnxruntime: pip install -e ".[onnx]"'


class FrameScorer(Protocol):
    """What a monitor needs from a backend: the error of the newest frame of a run and the
    errors of a time-ordered batch of checked frames (``(H, W, C)`` uint8 or float32)."""

    name: str

    def error(self, frame: np.ndarray) -> float: ...

    def errors(self, frames: np.ndarray) -> np.ndarray: ...

    def reset(self) -> None: ...


def onnx_available() -> bool:
    """Whether the ONNX backends can be built here (``onnx`` and ``onnxruntime`` import).

    >>> isinstance(onnx_available(), bool)
    True
    """
    try:
        import onnx  # noqa: F401
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


def make_scorer(detector: Detector, backend: str = "torch", *, threads: int | None = None) -> Any:
    """The :class:`FrameScorer` of ``detector`` on ``backend`` (module doc); ``threads``: the
    ONNX Runtime intra-op threads (default: torch's current number of threads).

    Raises ``DetectorError`` for an unknown backend, a window detector on an ONNX backend, or a
    missing ONNX Runtime (with the install command)."""
    if backend not in BACKENDS:
        raise DetectorError(f"unknown scoring backend {backend!r}; choose one of {BACKENDS}")
    if backend == "torch":
        return TorchScorer(detector)
    if detector.window != 1:
        raise DetectorError(
            f"the {detector.name} detector scores windows of {detector.window} frames: "
            f"it runs on the torch backend only, not {backend!r}"
        )
    if not onnx_available():
        raise DetectorError(ONNX_HINT)
    return OnnxScorer(detector, quantize=backend == "onnx-int8", threads=threads)


class TorchScorer:
    """The reference: the detector's :class:`~deepguard.monitors.ErrorStream` online and its
    ``decision_function`` on batches."""

    name = "torch"

    def __init__(self, detector: Detector) -> None:
        self.detector = detector
        self._stream = detector.stream()

    def error(self, frame: np.ndarray) -> float:
        """The eq.-5 error of ``frame``, the newest of the run."""
        return self._stream.update(frame)

    def errors(self, frames: np.ndarray) -> np.ndarray:
        """Per-frame errors of a time-ordered batch, float64."""
        return self.detector.decision_function(frames)

    def reset(self) -> None:
        """Start a new run (a window detector forgets its frames)."""
        self._stream.reset()


class _FrameErrors(nn.Module):
    """Raw pixel frames ``(N, H, W, C)`` float32 in, per-frame eq.-5 errors out: the
    detector's preprocessing and its own ``frame_errors`` (what is exported)."""

    def __init__(self, detector: Detector, preprocess: bool) -> None:
        super().__init__()
        self.detector, self.net, self.preprocess = detector, detector.network, preprocess

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        if self.preprocess:
            x = self.detector.preprocessing.apply(x)
        return self.detector.frame_errors(self.net, x, 0, x.shape[0])


@contextmanager
def _quiet() -> Any:
    """Hide the exporter's deprecation notes and the quantizer's advice on the root logger."""
    root = logging.getLogger()
    level = root.level
    root.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            yield
    finally:
        root.setLevel(level)


def export_onnx(detector: Detector, *, preprocess: bool = True) -> bytes:
    """The ONNX model (bytes) of ``detector``'s per-frame errors: raw float32 pixel frames in
    (``preprocess=True``) or preprocessed ``(N, C, H', W')`` input; the batch axis is dynamic.

    Exported by torch's ONNX exporter from the detector's own ``frame_errors``, so every
    architecture's error definition (the VAE's decoded mean, the CAE's convolutions) is the
    one that is run."""
    module = _FrameErrors(detector, preprocess).eval()
    shape = (
        (2, *detector.preprocessing.input_shape)
        if preprocess
        else (2, *detector.preprocessing.output_shape)
    )
    buffer = io.BytesIO()
    with _quiet(), torch.inference_mode():
        torch.onnx.export(
            module,
            (torch.zeros(shape),),
            buffer,
            dynamo=False,
            input_names=["frames"],
            output_names=["errors"],
            dynamic_axes={"frames": {0: "n"}, "errors": {0: "n"}},
            opset_version=17,
        )
    return buffer.getvalue()


#: Layers with fewer weights stay float32 in ``onnx-int8``: they cost next to nothing to read,
#: and quantizing a narrow activation (the VAE's 16-wide latent) moved the errors most
#: (measured on the quick demo's drives: largest relative error 7.2e-3 quantizing every layer,
#: 2.6e-3 keeping the small ones float, at the same speed).
MIN_QUANTIZED_WEIGHTS = 65_536


def _small_layers(model: Any) -> list[str]:
    """The MatMul/Gemm/Conv nodes of ``model`` whose weights are small (names as the
    quantizer knows them: a Gemm becomes a MatMul named ``<gemm>_MatMul``)."""
    sizes = {t.name: int(np.prod(t.dims)) for t in model.graph.initializer}
    small = []
    for node in model.graph.node:
        if node.op_type not in ("Gemm", "MatMul", "Conv", "ConvTranspose"):
            continue
        weights = max((sizes.get(name, 0) for name in node.input[1:2]), default=0)
        if weights < MIN_QUANTIZED_WEIGHTS:
            small.append(f"{node.name}_MatMul" if node.op_type == "Gemm" else node.name)
    return small


def quantize_onnx(model: bytes) -> bytes:
    """``model`` with the weights of its large MatMul/Gemm/Conv layers quantized to uint8
    (ONNX Runtime dynamic quantization; their input activations are quantized per call); the
    layers under :data:`MIN_QUANTIZED_WEIGHTS` weights stay float32. Unsigned weights: signed
    int8 weights moved the VAE's errors by ≈ 5 % (measured), unsigned by ≈ 0.03 %."""
    import onnx
    from onnxruntime.quantization import QuantType, quantize_dynamic

    small = _small_layers(onnx.load_from_string(model))
    with tempfile.TemporaryDirectory(prefix="deepguard-onnx-") as tmp:
        src, dst = Path(tmp) / "float.onnx", Path(tmp) / "int8.onnx"
        src.write_bytes(model)
        with _quiet():
            quantize_dynamic(src, dst, weight_type=QuantType.QUInt8, nodes_to_exclude=small)
        return dst.read_bytes()


class OnnxScorer:
    """ONNX Runtime on the exported errors graph (float32, or int8 weights with
    ``quantize=True``); the preprocessing runs inside the graph when it exports (an area
    resize by a whole factor), else in torch before it."""

    def __init__(self, detector: Detector, *, quantize: bool, threads: int | None = None) -> None:
        import onnxruntime as ort

        self.detector = detector
        self.quantized = quantize
        self.name = "onnx-int8" if quantize else "onnx"
        try:
            model, self.fused = export_onnx(detector, preprocess=True), True
        except Exception:  # noqa: BLE001 - e.g. an area resize by a fractional factor
            model, self.fused = export_onnx(detector, preprocess=False), False
        if quantize:
            model = quantize_onnx(model)
        options = ort.SessionOptions()
        options.intra_op_num_threads = threads or torch.get_num_threads()
        options.inter_op_num_threads = 1
        options.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
        options.log_severity_level = 3
        self.session = ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
        self._run = self.session.run

    def _input(self, frames: np.ndarray) -> np.ndarray:
        if self.fused:
            return np.ascontiguousarray(frames, dtype=np.float32)
        return self.detector.preprocess(frames).numpy()

    def error(self, frame: np.ndarray) -> float:
        """The eq.-5 error of one checked ``(H, W, C)`` frame."""
        return float(self._run(None, {"frames": self._input(frame[None])})[0][0])

    def errors(self, frames: np.ndarray) -> np.ndarray:
        """Per-frame errors of a batch of checked frames, float64: in chunks for float32; one
        frame per call for int8, whose activations are quantized over each call's input, so
        that a batch scores exactly as the frames stepped one by one."""
        arr = np.asarray(frames)
        if len(arr) == 0:
            return np.empty(0)
        size = 1 if self.quantized else 256
        chunks = [
            self._run(None, {"frames": self._input(arr[i : i + size])})[0]
            for i in range(0, len(arr), size)
        ]
        return np.concatenate(chunks).astype(np.float64)

    def reset(self) -> None:
        """Nothing to forget: every frame is scored on its own."""
