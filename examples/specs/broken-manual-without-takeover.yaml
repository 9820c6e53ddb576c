# violates: manual_only_by_takeover
# A spec with a design error the prover finds: an override hands the car to MANUAL (where the
# enforcer passes every command through) on a B1 verdict while stopped, although no human took
# over. Afterwards a B3 verdict at 15 m/s passes throttle 0.9 unchanged. `deepguard check` exits
# 1 naming manual_only_by_takeover (and outcome_safety) with the one-step trace
# NOMINAL --novelty=B1 stopped--> MANUAL.
name: broken-manual-without-takeover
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
  - {from: NOMINAL, band: B1, stopped: true, fault: false, to: MANUAL}
