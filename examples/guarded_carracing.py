"""Guard an ADS in the CarRacing loop, twice: with the gymnasium wrapper and by hand.

Needs the testbed extra (gymnasium[box2d], torch). Uses a trained DAVE-2 from the cache
(``deepguard collect && deepguard train-ads --model dave2``) if there is one, else an
untrained network (the loop runs the same, the car just drives badly).

    python examples/guarded_carracing.py
"""

from __future__ import annotations

import numpy as np

from deepguard.enforcer import Enforcer, Guard, compile_spec
from deepguard.monitors import Monitor, make_detector
from deepguard.proofs import prove
from deepguard.specs import load_spec, shipped_spec_path
from deepguard.testbed import ArtifactMissing
from deepguard.testbed.anomalies import AnomalyConfig, Ramp
from deepguard.testbed.data import cache_dir
from deepguard.testbed.guarded import AnomalyEnv, GuardedCarRacing
from deepguard.testbed.models import ADSDriver, build_model
from deepguard.testbed.sim import ZOOM_FRAMES, CarRacingSim, make_env

spec = load_spec(shipped_spec_path("deepguard-calibrated"))
try:
    ads = ADSDriver.load("dave2")
except ArtifactMissing:
    ads = ADSDriver(build_model("dave2"), "dave2")

# 1. a monitor of nominal frames: the cached one (deepguard.testbed.campaign.nominal_monitor)
#    or one trained here on a short drive of the ADS itself
try:
    monitor = Monitor.load(cache_dir() / "monitor-vae")
except Exception:  # noqa: BLE001 - any missing/old artifact: train a small one
    sim = CarRacingSim(seed=1)
    frames = [sim.reset()]
    for _ in range(400):
        frames.append(sim.step(ads.act(frames[-1], sim.state().speed)))
    sim.close()
    detector = make_detector("vae", epochs=3, progress=False)
    detector.fit(np.stack(frames[ZOOM_FRAMES:]))
    monitor = Monitor.from_detector(detector, spec, filter="ar")
enforcer = Enforcer(prove(compile_spec(spec)), bands=monitor.bands)  # only proved guards run

# 2. the gymnasium wrapper: fog rises, the guard edits O into O'. GuardedCarRacing is
#    deepguard.enforcer.GuardedEnv with CarRacing's speed and its zoom-in skipped; for another
#    env: GuardedEnv(env, monitor, enforcer, speed_fn=lambda env: <its speed in m/s>)
fog = AnomalyConfig(kind="fog", ramp=Ramp(start=100, duration=200))
env = GuardedCarRacing(AnomalyEnv(make_env(), fog), monitor, enforcer)
obs, _ = env.reset(seed=1001)
for t in range(400):
    obs, _, _, _, info = env.step(ads.act(obs, env.vehicle_speed()))
    g = info["deepguard"]
    if t % 50 == 0 or g["handover"]:
        print(
            f"gym  t={t:3d} state={g['state']:<10} level={g['level']} "
            f"O={np.round(g['action'], 2)} O'={np.round(g['edited_action'], 2)}"
        )
    if g["handover"]:
        print("hand-over requested: the human takes over")
        break
env.close()

# 3. a hand-written loop with the plain Guard
guard = Guard(monitor, enforcer)
guard.reset()
sim = CarRacingSim(seed=1002)
frame = sim.reset()
for _ in range(ZOOM_FRAMES):  # skip the zoom-in
    frame = sim.step(np.zeros(3))
for _ in range(200):
    command = ads.act(frame, sim.state().speed)
    out = guard.step(frame, command, speed=sim.state().speed)
    frame = sim.step(np.asarray(out.command))
print("plain loop:", out.decision.state, "after 200 steps")
sim.close()
