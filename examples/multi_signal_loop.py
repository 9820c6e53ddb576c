"""Guard a plain control loop with two signals (spec language v2): no simulator, no torch.

* ``novelty`` comes from a (fake) camera monitor: each frame is a fog density and the monitor
  returns a reconstruction-error-like score; the :class:`~deepguard.enforcer.Guard` calls it.
* ``drift`` is the vehicle's lateral drift from the lane centre (m): it is vehicle state, not
  computed from the frame. The car reports it with each step in its vehicle reading
  (``reading={"drift": ...}``), and the guard's ``OnReading(field="drift")`` monitor reads it.

The spec is speed dependent: a high drift at more than 15 m/s slows the car to 10 m/s; thick
fog (or a wild drift) stops it and hands over; the "driver" takes over and re-engages once the
fog has cleared. At the end a camera monitor that raises shows a fault of one signal.

Run: ``python examples/multi_signal_loop.py``
"""

from deepguard.enforcer import Enforcer, Guard, OnReading, compile_spec
from deepguard.proofs import check
from deepguard.specs import load_spec

SPEC = """
spec_version: 2
name: camera-and-drift
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 1.5}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.06, B3: 0.07}, description: camera autoencoder}
  drift: {cuts: {HIGH: 0.5, WILD: 1.0}, description: lateral drift from the lane centre (m)}
vehicle: {stop_speed: 0.5, speed_cuts: [15.0]}
actions:
  slow_to_10: {speed_limit: {target: 10.0, brake: 0.2, hold_throttle: 0.3}}
levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "drift >= HIGH"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: limit
    trigger: {any: ["novelty >= B2", {all: ["drift >= HIGH", "speed > 15"]}]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, slow_to_10]
  - name: stop
    trigger: {any: ["novelty >= B3", "drift >= WILD"]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, slow_to_10, emergency_brake,
              safe_disengagement]
timing: {warning_after: 3, recover_after: 25}   # a braking level holds >= 0.5 s (dwell_floor)
"""


class CameraMonitor:
    """A stand-in for deepguard.monitors.Monitor: the score grows with the fog in the frame."""

    def reset(self) -> None:
        pass

    def step(self, frame: float) -> float:
        return 0.03 + 0.05 * frame  # a raw score: the spec's cut points give its band


automaton = compile_spec(load_spec(SPEC))
report = check(automaton)
print(f"{report.spec_name}: {report.states} states x {report.symbols} symbols, ", end="")
print("proved" if report.holds else f"VIOLATED: {report.violated}")
DRIFT = OnReading(field="drift")  # the drift the car reports in its vehicle reading
guard = Guard({"novelty": CameraMonitor(), "drift": DRIFT}, Enforcer(automaton))


def weather(t: int) -> tuple[float, float]:
    """(fog density of the frame, lateral drift in m) at step t: a crosswind, then fog."""
    drift = 0.7 if 30 <= t < 70 else 0.1
    fog = max(0.0, min(1.0, (t - 110) / 30)) if 110 <= t < 200 else 0.0
    return fog, drift


speed, human, last_state = 18.0, "none", ""
for t in range(240):
    fog, drift = weather(t)
    ads_command = (0.0, 0.6 if speed < 18 else 0.0, 0.0)  # a cruise control at 18 m/s
    out = guard.step(fog, ads_command, speed, human=human, reading={"drift": drift})
    d = out.decision
    steer, throttle, brake = d.command
    speed = max(0.0, speed + 0.5 * throttle - 1.5 * brake - 0.05)  # crude longitudinal model
    human = "none"
    if d.handover:
        human = "takeover"  # the driver answers the hand-over request
    elif d.mode == "manual" and fog == 0.0:
        human = "reengage"  # the fog has cleared: give control back
    if d.state.split(".")[0] != last_state or t % 20 == 0:
        print(
            f"t={t:3d} fog={fog:.2f} drift={drift:.1f} {d.band:<22} {d.state:<13} "
            f"O'=({throttle:.2f}, {brake:.2f}) speed={speed:5.2f}"
        )
        last_state = d.state.split(".")[0]

audit = guard.enforcer.audit
print(f"\n{audit.last_seq} audited decisions, {audit.intervention_count} interventions")


class BrokenCamera(CameraMonitor):
    def step(self, frame: float) -> float:
        raise RuntimeError("camera frame dropped")


broken = Guard({"novelty": BrokenCamera(), "drift": DRIFT}, Enforcer(automaton))
d = broken.step(0.0, (0.0, 0.6, 0.0), 12.0, reading={"drift": 0.1}).decision
print(f"a raising camera monitor: {d.band}, {d.state}, O'={tuple(d.command)}, fault={d.fault}")
print(f"  reason: {d.reason}")
