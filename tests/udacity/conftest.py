"""Fixtures of the Udacity-bridge tests: a generated recording, a DAVE-2 and a VAE monitor
trained on it in seconds, and a factory of real bridges behind real servers on 127.0.0.1."""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("socketio")
pytest.importorskip("eventlet")


@pytest.fixture(autouse=True, scope="session")
def _one_thread() -> None:
    import torch

    torch.set_num_threads(1)


@pytest.fixture(scope="session")
def recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The nominal training recording (driving_log.csv + IMG/)."""
    from deepguard.testbed.udacity.synthetic import write_recording

    return write_recording(tmp_path_factory.mktemp("rec"), frames=120, seed=0)


@pytest.fixture(scope="session")
def unseen(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Another nominal recording (another seed): the frames the bridge is tested on."""
    from deepguard.testbed.udacity.synthetic import write_recording

    return write_recording(tmp_path_factory.mktemp("unseen"), frames=40, seed=7)


@pytest.fixture(scope="session")
def ads_dir(recording: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A DAVE-2 trained by train_udacity on the recording (one short epoch)."""
    from deepguard.testbed.models import TrainConfig
    from deepguard.testbed.udacity.driver import train_udacity

    out = tmp_path_factory.mktemp("ads")
    cfg = TrainConfig(epochs=1, batch_size=32, threads=1, max_samples=64)
    train_udacity(recording, out, "dave2", cfg, progress=False)
    return out


@pytest.fixture(scope="session")
def spec() -> Any:
    from deepguard.specs import load_spec, shipped_spec_path

    return load_spec(shipped_spec_path("deepguard-calibrated"))


@pytest.fixture(scope="session")
def monitor_dir(recording: Path, spec: Any, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A VAE monitor on the full 320×160 frame (resized to 20×40), calibrated at FAR bands."""
    from deepguard.monitors import Monitor, load_frames, make_detector

    frames = load_frames(recording)
    det = make_detector(
        "vae",
        input_shape=frames.shape[1:],
        crop=(0, 0, 0, 0),
        resize=(20, 40),
        epochs=15,
        val_fraction=0.3,
        progress=False,
    ).fit(frames)
    out = tmp_path_factory.mktemp("monitor")
    Monitor.from_detector(det, spec).save(out)
    return out


class Rig:
    """A real bridge (the trained ADS and monitor, the spec's enforcer, an audit log and a run
    CSV in ``folder``) behind a real server on a free port of 127.0.0.1; ``frames`` keeps the
    bridge's view of every telemetry (its :class:`Frame`), in order."""

    def __init__(self, ads_dir: Path, monitor_dir: Path, spec: Any, folder: Path) -> None:
        from deepguard.enforcer import AuditLog, Enforcer, compile_spec
        from deepguard.monitors import Monitor
        from deepguard.testbed.recording import RunRecorder
        from deepguard.testbed.udacity.bridge import UdacityBridge
        from deepguard.testbed.udacity.driver import UdacityDriver
        from deepguard.testbed.udacity.server import UdacityServer

        self.folder = folder
        self.audit_path, self.log_path = folder / "audit.jsonl", folder / "run.csv"
        monitor = Monitor.load(monitor_dir)
        self.audit = AuditLog.open(self.audit_path)
        enforcer = Enforcer(compile_spec(spec), bands=monitor.bands, audit=self.audit)
        recorder = RunRecorder(self.log_path, model="dave2", detector="vae")
        self.bridge = UdacityBridge(
            UdacityDriver.load(ads_dir), monitor, enforcer, recorder=recorder
        )
        self.frames: list[Any] = []
        process = self.bridge.process

        def keep(data: object) -> Any:
            frame = process(data)
            self.frames.append(frame)
            return frame

        self.bridge.process = keep  # type: ignore[method-assign]
        self.server = UdacityServer(self.bridge, port=0).start()
        self.port = self.server.port

    def audit_records(self) -> list[dict[str, Any]]:
        lines = self.audit_path.read_text().splitlines()
        return [json.loads(line) for line in lines if line.strip()]

    def close(self) -> None:
        self.server.stop()
        self.bridge.close()
        self.audit.close()


@pytest.fixture
def rig(ads_dir: Path, monitor_dir: Path, spec: Any, tmp_path: Path) -> Iterator[Rig]:
    r = Rig(ads_dir, monitor_dir, spec, tmp_path)
    yield r
    r.close()
