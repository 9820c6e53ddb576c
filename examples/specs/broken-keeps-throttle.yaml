# violates: same_step_reaction
# A spec with a design error the prover finds: the "emergency brake" leaves throttle at 0.3,
# so a B3 verdict does not cut throttle in the same step. `deepguard check` exits 1 and prints
# the shortest trace that shows it. Since issue 19 the same design error also breaks the
# absolute floor of an emergency stop (absolute_floors), the decisive signal's stop
# (decisive_signals), the braked hand-over (handover_brakes, safe_disengagement) and the fault
# reaction (fail_safe_fault, outcome_safety): seven properties, one cause.
name: broken-keeps-throttle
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
  speed_reduction: {max_throttle: 0.5}
  emergency_brake: {max_throttle: 0.3, min_brake: 0.8}
timing: {warning_after: 3, recover_after: 10}
