# violates: bounded_healing
# A spec with a design error the prover finds (issue 19): an override ends L1's
# self-healing episode after one calm frame, so a verdict alternating B1/N (an intermittent
# anomaly) is healed for ever and the lane-departure warning never comes (a lasting B1 is
# still warned about on its fourth frame). `deepguard check` exits 1 naming bounded_healing
# with the trace NOMINAL --novelty=B1--> L1.heal1 --novelty=N--> NOMINAL [identity].
name: broken-heal-forgets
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
timing: {warning_after: 3, recover_after: 25}
overrides:
  - {from: L1.heal1, band: N, fault: false, to: NOMINAL}
