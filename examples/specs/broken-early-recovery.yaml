# violates: recovery_dwell
# A spec with a design error the prover finds: an override drops L2 (speed reduction) after a
# single nominal step although timing.recover_after asks for 10, so a flickering B2 verdict
# lifts the speed limit every other frame. Bounded recovery (an upper bound) still holds, which
# is why the first catalogue certified it. `deepguard check` exits 1 naming recovery_dwell with
# the trace NOMINAL --novelty=B2--> L2.r0 --novelty=N--> NOMINAL.
name: broken-early-recovery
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
  - {from: L2.r0, band: N, fault: false, to: NOMINAL}
