# The paper's guard (specs/deepguard-calibrated.yaml) for the highway-env testbed, written in
# spec language v2: the camera autoencoder's novelty alone, its cuts false-alarm rates of the
# nominal drives (B1 0.05, B2 0.01, B3 0.001); self-healing and warning (L1), speed reduction
# (L2), emergency brake and hand-over (L3). highway-env's policy runs at 5 Hz, so the paper's
# times at 50 fps become steps at 5 fps: one self-healing step (0.1 s -> 0.2 s) and 3 calm
# steps to recover (0.5 s -> 0.6 s, the dwell floor). Proved by
# `deepguard check examples/specs/highway-paper.yaml`.
spec_version: 2
name: highway-paper
description: the paper's guard (novelty only, calibrated bands) at highway-env's 5 Hz

requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 1.0,
        description: "|lateral offset| from the centre of the car's lane below 1 m"}
  SR2: {kind: no_collision, description: no collision with another vehicle}

signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01, B3: 0.001},
            description: AR-filtered VAE reconstruction error of the rendered grayscale view}

vehicle: {stop_speed: 0.5}

actions:
  speed_reduction: {max_throttle: 0.05, min_brake: 0.0}
  emergency_brake: {max_throttle: 0.0, min_brake: 0.8}

levels:
  - name: L1
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: L2
    trigger: "novelty >= B2"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: L3
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]

timing: {warning_after: 1, recover_after: 3, fps: 5.0}
