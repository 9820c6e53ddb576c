# A two-signal, four-level guard (spec language v2): the camera autoencoder's novelty and the
# driving model's own uncertainty. A level fires when either signal reaches its band; "agree"
# fires only when both do. Proved by `deepguard check examples/specs/v2-two-signals.yaml`.
spec_version: 2
name: two-signal-four-level
description: novelty x uncertainty, four graded levels
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision, max_wheels_off_road: 3}
signals:
  novelty: {scale: error, cuts: {B1: 0.05, B2: 0.059, B3: 0.069}, description: autoencoder}
  uncertainty: {scale: error, cuts: {B1: 0.2, B2: 0.35, B3: 0.6}, description: ADS dropout}
actions:
  firm_slowdown: {max_throttle: 0.0, min_brake: 0.3, description: "cut throttle, light brake"}
levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "uncertainty >= B1"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: {any: ["novelty >= B2", "uncertainty >= B2"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: agree
    trigger: {all: ["novelty >= B2", "uncertainty >= B2"]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, firm_slowdown]
    recover_after: 50
  - name: stop
    trigger: {any: ["novelty >= B3", "uncertainty >= B3"]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, firm_slowdown,
              emergency_brake, safe_disengagement]
timing: {warning_after: 5, recover_after: 25, fps: 50.0}
