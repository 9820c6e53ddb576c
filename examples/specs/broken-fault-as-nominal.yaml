# violates: fail_safe_fault
# A spec with a design error the prover finds: `fault_band: N` treats a monitor fault (a NaN
# score, a dead camera) as a nominal verdict, so the command passes unchanged at speed and a
# stream of faults walks L2 back to NOMINAL. `deepguard check` exits 1 naming fail_safe_fault
# (and outcome_safety) with the one-step trace NOMINAL --novelty=fault--> NOMINAL [identity].
name: broken-fault-as-nominal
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
timing: {warning_after: 3, recover_after: 10, fault_band: N}
