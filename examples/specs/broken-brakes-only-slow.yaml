# violates: escalation_order
# A spec with a design error the prover finds (issue 19): B3 brakes at or below 20 m/s but
# above 20 m/s only caps the throttle, so the guard protects least when the car is fastest.
# Escalation is monotone in the band in every speed zone, which is why the catalogue before
# issue 19 certified it; it is not monotone in the speed zone. `deepguard check` exits 1 naming
# escalation_order (and decisive_signals) with the trace
# NOMINAL --novelty=B3 speed>20--> slow.r0 [throttle<=0.1, warning].
spec_version: 2
name: broken-brakes-only-slow
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
vehicle: {speed_cuts: [20.0]}
levels:
  - name: caution
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: stop
    trigger: {all: ["novelty >= B3", "speed <= 20"]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
