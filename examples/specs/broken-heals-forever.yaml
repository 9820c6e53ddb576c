# violates: bounded_healing
# A spec with a design error the prover finds: an override sends the last self-healing state
# back to the first, so under a lasting B1 verdict the guard "heals" for ever with the identity
# edit and never raises the lane-departure warning. `deepguard check` exits 1 naming
# bounded_healing.
name: broken-heals-forever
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
  - {from: L1.heal3, band: B1, fault: false, to: L1.heal1}
