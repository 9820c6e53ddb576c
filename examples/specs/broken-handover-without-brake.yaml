# violates: handover_brakes
# A spec with a design error the prover finds (issue 19): the `ask_driver` level requests
# the hand-over at speed with only a throttle cap, so the human is handed a moving car that the
# guard is not braking. `deepguard check` exits 1 naming handover_brakes with the trace
# NOMINAL --novelty=B2--> ask_driver.r0 [throttle<=0.1, warning, hand-over request].
spec_version: 2
name: broken-handover-without-brake
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
actions:
  take_over_please: {handover: true, warning: true}
levels:
  - name: caution
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: ask_driver
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction, take_over_please]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, take_over_please,
              emergency_brake, safe_disengagement]
