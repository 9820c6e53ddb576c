# DeepGuard paper spec with bands given as false-alarm rates (resolved by a Gamma calibration
# of nominal errors: θ = F⁻¹(1 − FAR)). Levels and timing as in deepguard.yaml.
spec_version: 1
name: deepguard-calibrated
description: >
  Bands as false-alarm rates: B1 at FAR 0.05 (the paper's operating point), the warning cut at
  0.025, B2 at 0.01, B3 at 0.001.

requirements:
  SR1:
    kind: lane_keeping
    description: The vehicle must follow the centre of the lane
    max_cross_track_error: 3.0        # metres (CarRacing road half-width is 40/6 ≈ 6.67)
  SR2:
    kind: no_collision
    description: No collision (the vehicle stays on the road surface)
    max_wheels_off_road: 3            # all four wheels off the road is a violation

bands:
  scale: far
  B1: 0.05
  warn: 0.025
  B2: 0.01
  B3: 0.001

levels:
  L1:
    trigger: B1
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
    description: tolerate a short transient, then warn the driver of a lane departure
  L2:
    trigger: B2
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction]
    description: L1 plus speed reduction
  L3:
    trigger: B3
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
    description: L2 plus automatic emergency brake, then hand-over once stopped

actions:
  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}
  emergency_brake: {max_throttle: 0.0, min_brake: 0.8}

timing:
  warning_after: 5                    # self-healing steps tolerated in B1 before the warning
  recover_after: 25                   # consecutive nominal steps to leave L1 / L2
  stop_speed: 0.5                     # m/s
  fault_band: B3                      # a monitor fault is treated as the highest band
  fps: 50
