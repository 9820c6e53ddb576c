"""Step the enforcer in a plain Python control loop: no simulator, no torch.

A toy ADS always asks for throttle 0.6; a toy monitor's score rises as fog thickens and clears.
The enforcer edits the command O into O′ and hands over once the car is stopped; the "human"
takes over, drives out of the fog, and re-engages the automation.

Run: ``python examples/plain_loop.py``
"""

from deepguard.enforcer import Enforcer, compile_spec
from deepguard.specs import load_spec, shipped_spec_path

spec = load_spec(shipped_spec_path("deepguard"))
enforcer = Enforcer(compile_spec(spec), bands=spec.signals["novelty"].resolve())

speed = 12.0  # m/s
human = "none"
for t in range(220):
    fog = max(0.0, min(1.0, (t - 20) / 60)) if t < 150 else 0.0
    score = 0.03 + 0.05 * fog  # reconstruction error grows with the fog
    ads_command = (0.0, 0.6 if speed < 12 else 0.0, 0.0)  # a cruise-control ADS: steer, gas, brake
    decision = enforcer.step(score, ads_command, speed, human=human)
    steer, throttle, brake = decision.command
    speed = max(0.0, speed + 0.5 * throttle - 1.5 * brake - 0.05)  # crude longitudinal model
    human = "none"
    if decision.handover:
        human = "takeover"  # the driver answers the hand-over request
    elif decision.mode == "manual" and score < spec.signals["novelty"].cuts["B1"]:
        human = "reengage"  # out of the fog: give control back
    if t % 10 == 0 or decision.state in ("DISENGAGED", "MANUAL") and t % 5 == 0:
        print(
            f"t={t:3d} score={score:.3f} {decision.band:>3} {decision.state:<10} "
            f"O'=({throttle:.2f}, {brake:.2f}) speed={speed:5.2f}"
        )

print(
    f"\n{enforcer.audit.last_seq} audited decisions, "
    f"{enforcer.audit.intervention_count} interventions; final state {enforcer.state}"
)
