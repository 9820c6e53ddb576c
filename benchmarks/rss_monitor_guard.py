"""Peak RSS of a monitor + enforcer process (a row of ``deepguard bench``): loads a saved
monitor, builds the guard of ``deepguard-calibrated`` from it (the testbed's one guard builder,
:func:`deepguard.testbed.guard_builder.guard_of_spec`), steps it STEPS times over the saved
frames, prints one JSON line (``ru_maxrss_kb``).

Run: ``python benchmarks/rss_monitor_guard.py MONITOR_DIR FRAMES.npy [STEPS] [THREADS]``.
"""

from __future__ import annotations

import json
import resource
import sys


def main(argv: list[str]) -> int:
    """Step the guard and print the figure."""
    import numpy as np
    import torch

    from deepguard.monitors import Monitor
    from deepguard.testbed.guard_builder import guard_of_spec

    monitor_dir, frames_file = argv[0], argv[1]
    steps = int(argv[2]) if len(argv) > 2 else 500
    torch.set_num_threads(int(argv[3]) if len(argv) > 3 else 1)
    guard = guard_of_spec("deepguard-calibrated", Monitor.load(monitor_dir))
    frames = np.load(frames_file)
    for i in range(steps):
        guard.step(frames[i % len(frames)], (0.05, 0.5, 0.0), 8.0)
    print(json.dumps({"ru_maxrss_kb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
