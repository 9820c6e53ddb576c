# violates: fail_safe_fault
# A spec with a design error the prover finds: `fault_band: B2` treats a monitor fault as B2,
# whose level (L2) only caps throttle at 0.05: a guard that cannot see keeps driving. (Were L2
# to brake, the fault band below the top trigger would be a warning, not an error.)
# `deepguard check` exits 1 naming fail_safe_fault.
name: broken-fault-below-top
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
actions:
  speed_reduction: {max_throttle: 0.05}
timing: {warning_after: 3, recover_after: 10, fault_band: B2}
