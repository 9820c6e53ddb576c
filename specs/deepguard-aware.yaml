# DeepGuard-aware: the combined guard (spec language v2, docs/spec-language.md). The camera
# autoencoder's novelty says the scene is unfamiliar; it warns and eases off, but it never stops
# the car by itself, because an unfamiliar image does not mean this ADS fails. The vehicle's own
# lateral drift (localization: cross-track error and time to line crossing) decides the stop,
# and novelty tightens that decision: under novelty a smaller drift already stops the car.
# Every cut point is a false-alarm rate of the ADS's *own* nominal driving (the testbed
# calibrates them on nominal drives of unseen tracks; no anomaly is ever used), so the same
# file fits any ADS. Proved by `deepguard check specs/deepguard-aware.yaml`.
spec_version: 2
name: deepguard-aware
description: novelty warns and slows, drift (tightened by novelty) stops

requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0,
        description: The vehicle must follow the centre of the lane}
  SR2: {kind: no_collision, max_wheels_off_road: 3,
        description: No collision (the vehicle stays on the road surface)}

signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01},
            description: AR-filtered autoencoder reconstruction error of the camera frame}
  cte: {scale: far, cuts: {B1: 0.01, B2: 0.001},
        description: "|cross-track error| (m) from localization"}
  tlc: {scale: far, cuts: {B1: 0.01, B2: 0.001},
        description: time-to-line-crossing urgency (1/s) from cross-track error and its rate}

vehicle: {stop_speed: 0.5}

actions:
  ease_off: {max_throttle: 0.3, description: cap the throttle while the scene is unfamiliar}

levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "cte >= B1", "tlc >= B1"]}
    protects: [SR1]
    actions: [lane_departure_warning]
  - name: ease
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [lane_departure_warning, ease_off]
  - name: stop
    trigger:
      any:
        - "cte >= B2"
        - "tlc >= B2"
        - {all: ["novelty >= B2", "cte >= B1"]}
        - {all: ["novelty >= B2", "tlc >= B1"]}
    protects: [SR1, SR2]
    actions: [lane_departure_warning, ease_off, emergency_brake, safe_disengagement]

timing: {warning_after: 5, recover_after: 25, fps: 50.0}
