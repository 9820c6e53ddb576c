"""Telemetry round-trip latency of the Udacity bridge, without the simulator.

Generates 320×160 recordings, trains DAVE-2 (``train_udacity``) and a VAE monitor on the full
frame resized to 80×160 (SelfOracle's / ThirdEye's VAE input), serves them with
``UdacityServer`` on 127.0.0.1 (audit log and run CSV on disk, as ``deepguard serve udacity``
does) and replays unseen frames with a Socket.IO client of the simulator's revision, one
telemetry at a time as the simulator sends them. Prints the client's round trip and the
bridge's own processing time per frame (p50 / p99 / max, ms) as JSON.

    python examples/udacity/latency.py [--frames 400] [--threads 1 2]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path


def train(work: Path, resize: tuple[int, int]) -> None:
    """DAVE-2 and a VAE monitor trained on a generated recording, saved in ``work``."""
    import torch

    from deepguard.monitors import Monitor, load_frames, make_detector
    from deepguard.specs import load_spec, shipped_spec_path
    from deepguard.testbed.models import TrainConfig
    from deepguard.testbed.udacity.driver import train_udacity
    from deepguard.testbed.udacity.synthetic import write_recording

    torch.set_num_threads(2)
    recording = write_recording(work / "train", frames=300, seed=0)
    train_udacity(recording, work / "ads", "dave2", TrainConfig(epochs=2), progress=False)
    frames = load_frames(recording)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    vae = make_detector(
        "vae", input_shape=frames.shape[1:], crop=(0, 0, 0, 0), resize=resize, progress=False
    )
    Monitor.from_detector(vae.fit(frames), spec).save(work / "monitor")


def measure(work: Path, messages: list, threads: int) -> dict:
    """Serve the trained pair (audit log and run CSV on disk) and replay ``messages``."""
    import torch

    from deepguard.enforcer import AuditLog, Enforcer, compile_spec
    from deepguard.monitors import Monitor
    from deepguard.specs import load_spec, shipped_spec_path
    from deepguard.testbed.recording import RunRecorder
    from deepguard.testbed.udacity.bridge import UdacityBridge
    from deepguard.testbed.udacity.driver import UdacityDriver
    from deepguard.testbed.udacity.replay import replay
    from deepguard.testbed.udacity.server import UdacityServer

    torch.set_num_threads(threads)
    spec = load_spec(shipped_spec_path("deepguard-calibrated"))
    monitor = Monitor.load(work / "monitor")
    audit = AuditLog.open(work / f"audit-{threads}.jsonl")
    enforcer = Enforcer(compile_spec(spec), bands=monitor.bands, audit=audit)
    recorder = RunRecorder(work / f"run-{threads}.csv", model="dave2", detector="vae")
    driver = UdacityDriver.load(work / "ads", threads=threads)
    bridge = UdacityBridge(driver, monitor, enforcer, recorder=recorder)
    with UdacityServer(bridge, port=0) as server:
        t0 = time.perf_counter()
        result = replay(server.port, messages, warmup=20)
        seconds = time.perf_counter() - t0
    bridge.close()
    audit.close()
    return {
        "torch_threads": threads,
        "frames": len(result.replies),
        "fps": round(len(messages) / seconds, 1),
        "load_average_1min": round(os.getloadavg()[0], 2),
        "round_trip": {k: round(v, 2) for k, v in result.latency().items()},
        "bridge_processing": {k: round(v, 2) for k, v in bridge.stats.latency().items()},
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=400, help="frames replayed (400)")
    parser.add_argument("--threads", type=int, nargs="+", default=[1], help="torch threads (1)")
    parser.add_argument("--resize", default="80x160", help="VAE input HxW (80x160)")
    args = parser.parse_args()

    from deepguard.testbed.udacity.replay import recording_payloads
    from deepguard.testbed.udacity.synthetic import write_recording

    h, w = (int(v) for v in args.resize.split("x"))
    work = Path(tempfile.mkdtemp(prefix="udacity-latency-"))
    train(work, (h, w))
    messages = list(recording_payloads(write_recording(work / "test", args.frames + 20, seed=1)))
    runs = [measure(work, messages, threads) for threads in args.threads]
    print(json.dumps({"vae_input": f"3x{h}x{w}", "cpus": os.cpu_count(), "runs": runs}, indent=2))


if __name__ == "__main__":
    main()
