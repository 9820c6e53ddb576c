# violates: transparency
# A deliberately broken v2 spec: the "limit" level is triggered by the speed alone, so the
# guard intervenes at 16 m/s although every signal is nominal (O' != O under nominal input).
# `deepguard check` rejects it with exit 1 and the trace
#   NOMINAL --novelty=N speed>15--> limit.r0 [throttle<=0, brake>=0.2, warning]
spec_version: 2
name: broken-speed-alone
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
vehicle: {speed_cuts: [15.0]}
actions:
  slow_to_10: {speed_limit: {target: 10.0}}
levels:
  - name: warn
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: limit
    trigger: {any: ["novelty >= B2", "speed > 15"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, slow_to_10]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, slow_to_10, emergency_brake,
              safe_disengagement]
