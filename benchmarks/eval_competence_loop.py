"""The loop ratio of the competence signals: steps per second of ``testbed.loop.drive``
guarded by a guard that reads ``reference`` or ``risk``, over unguarded, as
``benchmarks/bench_signals.py`` measures the other signals.

Each guard is the shipped ``deepguard-aware`` spec with ``cte`` replaced by the signal, its
cut points at 10⁶ (no score reaches them: the guard computes every signal, never edits) and
``novelty`` a zero-cost stand-in, so the ratio is the cost of the map reading, the signal and
the guard. The ADS is the full demo's DAVE-2 (``eval_competence.py``); ``risk`` uses the
leave-fog-out model that ``eval_competence.py`` saved. ``--pairs`` pairs of ``--steps``-step
runs on track 2000, alternating; the ratio of the best runs (other load only slows a run).

    .venv/bin/python benchmarks/eval_competence_loop.py \
        --json examples/results/competence/loop.json
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import eval_competence as ec  # noqa: E402


class _Calm:
    """A camera monitor that costs nothing: every frame nominal."""

    bands = None

    def reset(self) -> None:
        pass

    def step(self, frame: object) -> Any:
        from deepguard.specs import Verdict

        return Verdict(zone=0, score=0.0, error=0.0)


def guard_of(signal: str, stage: Any, folder: Path) -> Any:
    """``deepguard-aware`` reading ``signal`` (monitor of ``stage``) instead of ``cte``."""
    import numpy as np

    from deepguard.monitors.signals import SignalMonitor
    from deepguard.testbed.guard_builder import GuardMonitors, build_guard
    from deepguard.testbed.guards import load_guard

    text = Path("specs/deepguard-aware.yaml").read_text().replace("cte", signal)
    text = text.replace("name: deepguard-aware", f"name: aware-{signal}")
    (folder / f"{signal}.yaml").write_text(text)
    plan = load_guard(str(folder / f"{signal}.yaml"))
    monitor = SignalMonitor(stage, name=signal)
    monitor.fit_bands(np.zeros(10), cuts={"B1": 1e6, "B2": 2e6, "B3": 3e6})
    return build_guard(plan, GuardMonitors(_Calm(), {signal: monitor}, rebanded=False))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=Path("runs/cache"))
    parser.add_argument("--runs", type=Path, default=Path("runs/competence"))
    parser.add_argument("--steps", type=int, default=300)
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)

    from deepguard.monitors.reference import ReferenceDisagreement
    from deepguard.monitors.risk import RiskSignal
    from deepguard.monitors.risk_model import RiskModel
    from deepguard.testbed.loop import DriveConfig, drive

    t0 = time.perf_counter()
    driver, _ = ec.ads_and_config(args.cache)
    model = RiskModel.load(args.runs / "risk-models" / "fog")
    track = ec.TEST_TRACKS[0]
    out: dict[str, Any] = {"steps": args.steps, "pairs": args.pairs, "track": track}
    with tempfile.TemporaryDirectory() as tmp:
        for signal, stage in (("reference", ReferenceDisagreement()), ("risk", RiskSignal(model))):
            guard = guard_of(signal, stage, Path(tmp))
            plain, guarded = [], []
            for _ in range(args.pairs):
                r = drive(DriveConfig(track=track, steps=args.steps), driver)
                plain.append(r.steps_per_second)
                config = DriveConfig(track=track, steps=args.steps, guarded=True)
                r = drive(config, driver, guard)
                assert r.interventions == 0 and r.max_level == 0, "the guard edited a command"
                guarded.append(r.steps_per_second)
            best_plain, best_guarded = max(plain), max(guarded)
            out[signal] = {
                "unguarded_steps_per_s": round(best_plain, 1),
                "guarded_steps_per_s": round(best_guarded, 1),
                "ratio_best": round(best_guarded / best_plain, 3),
                "added_ms_per_step": round(1e3 * (1 / best_guarded - 1 / best_plain), 3),
            }
    out["seconds"] = round(time.perf_counter() - t0, 1)
    text = json.dumps(out, indent=2)
    if args.json:
        args.json.write_text(text + "\n")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
