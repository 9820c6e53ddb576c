# violates: handover_exit
# A spec with a design error the prover finds (issue 19): an override lets a re-engage on a
# calm verdict cancel the latched top level into `caution`, also at speed, so the emergency
# brake is lifted without the hand-over the top level promises. `deepguard check` exits 1
# naming handover_exit with the trace
# NOMINAL --novelty=B3--> stop --novelty=N reengage--> caution.r0 [warning].
spec_version: 2
name: broken-reengage-cancels-latch
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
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
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
overrides:
  - {from: stop, to: caution, bands: {novelty: N}, human: reengage}
