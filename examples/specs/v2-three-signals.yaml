# A three-signal guard (spec language v2): camera novelty, ADS uncertainty and the vehicle-state
# drift, with the fail-safe of a fault in ANY signal at the top level (the default).
spec_version: 2
name: three-signal
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
  uncertainty: {cuts: {B1: 0.2, B2: 0.35, B3: 0.6}}
  drift: {cuts: {B1: 0.5, B2: 1.0}, role: advisory}   # never stops the car on its own
vehicle: {speed_cuts: [15.0]}
levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "uncertainty >= B1", "drift >= B1"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: {any: ["novelty >= B2", "uncertainty >= B2",
                    {all: ["drift >= B2", "speed > 15"]}]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: stop
    trigger: {any: ["novelty >= B3", "uncertainty >= B3", {all: ["novelty >= B2", "drift >= B2"]}]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
