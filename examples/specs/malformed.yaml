# A malformed spec: `deepguard check` exits 2 and names each field with its line.
name: malformed
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
bands:
  B1: 0.05
  B2: 0.045          # out of order: must be above B1
  B3: 0.069
levels:
  L1: {trigger: B1, protects: [SR1], actions: [self_healing, lane_departure_warning]}
  L2: {trigger: B2, protects: [SR1], actions: [self_healing, lane_departure_warning,
       speed_reduction]}
  L3: {trigger: B3, protects: [SR1], actions: [self_healing, lane_departure_warning,
       speed_reduction, emergency_brake, safe_disengagement]}
timing:
  recover_after: ten   # wrong type
  brake_delay: 3       # unknown key
