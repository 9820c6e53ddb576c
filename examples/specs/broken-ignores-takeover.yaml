# violates: takeover_honoured
# A spec with a design error the prover finds: an override ignores the human's takeover while
# the car brakes in L3, so the human who grabs the wheel never gets control. `deepguard check`
# exits 1 naming takeover_honoured with the trace
# NOMINAL --novelty=B3--> L3 --novelty=B3 takeover--> L3.
name: broken-ignores-takeover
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
  - {from: L3, band: B3, human: takeover, to: L3}
