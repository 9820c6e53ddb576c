# A speed-dependent guard (spec language v2): above 15 m/s a B1 novelty already slows the car
# to 10 m/s (speed_limit: throttle 0 and a light brake above the target, a throttle cap at or
# below it). Speed cut points make the speed a finite zone of the alphabet (stopped lowest).
spec_version: 2
name: speed-dependent
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
vehicle: {stop_speed: 0.5, speed_cuts: [15.0]}
actions:
  slow_to_10: {speed_limit: {target: 10.0, brake: 0.2, hold_throttle: 0.3}}
levels:
  - name: warn
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: limit
    trigger: {any: ["novelty >= B2", {all: ["novelty >= B1", "speed > 15"]}]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, slow_to_10]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, slow_to_10, emergency_brake,
              safe_disengagement]
