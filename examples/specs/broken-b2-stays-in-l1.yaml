# violates: level_response
# A spec with a design error the prover finds: an override keeps the car in L1 on a B2 verdict
# once L1 is active, so speed reduction (L2) is never applied after a B1 warning: a B2 verdict
# at speed passes throttle 0.9 unchanged. Escalation order still holds (B2 never gets a lower
# level than B1), which is why the first catalogue certified it. `deepguard check` exits 1
# naming level_response with the trace NOMINAL --novelty=B1--> L1.heal1 --novelty=B2--> L1.r0.
name: broken-b2-stays-in-l1
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
  SR2: {kind: no_collision}
bands: {scale: error, B1: 0.05, B2: 0.059, B3: 0.069}
levels:
  L1: {trigger: B1, protects: [SR1], actions: [self_healing, lane_departure_warning]}
  L2: {trigger: B2, protects: [SR1, SR2],
       actions: [self_healing, lane_departure_warning, speed_reduction]}
  L3: {trigger: B3, protects: [SR1, SR2],
       actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
                 safe_disengagement]}
timing: {warning_after: 3, recover_after: 10, fault_band: B3}
overrides:
  - {from: L1, band: B2, fault: false, to: L1}
