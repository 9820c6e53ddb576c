# violates: safe_disengagement
# A spec with a design error the prover finds: L3 lists safe_disengagement, but overrides keep
# a stopped car in L3 under every band, so the guard itself never requests the hand-over
# (DISENGAGED is reachable only after a human `reengage`). `deepguard check` exits 1 naming
# safe_disengagement with the trace NOMINAL --novelty=B3--> L3 --novelty=N stopped--> L3.
name: broken-never-hands-over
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
  - {from: L3, band: N, stopped: true, to: L3}
  - {from: L3, band: B1, stopped: true, to: L3}
  - {from: L3, band: B2, stopped: true, to: L3}
  - {from: L3, band: B3, stopped: true, to: L3}
