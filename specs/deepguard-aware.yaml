# DeepGuard-aware: the combined guard (spec language v2, docs/spec-language.md; design and
# measurements in docs/aware-guard.md). The camera autoencoder's novelty says the scene is
# unfamiliar: it warns and eases the car down to 16 m/s, but never stops it by itself, because
# an unfamiliar image does not mean that this ADS fails. The vehicle's own lateral drift (the
# cross-track error from localization) decides: a drift under novelty slows the car to 12 m/s
# (the ADS's own cornering range), a larger one under novelty, or a drift that nominal driving
# shows only once in a thousand steps whatever the camera sees, stops it and hands over.
# Every cut point is a false-alarm rate of the ADS's *own* nominal driving (the testbed
# calibrates them on nominal drives of unseen tracks; no anomaly is ever used), so the same
# file fits any ADS. `role: advisory` declares, for review, that novelty alone never stops the
# car; cte is decisive (the default): its top band alone brakes and hands over. Proved by `deepguard check specs/deepguard-aware.yaml`.
spec_version: 2
name: deepguard-aware
description: novelty warns and eases off; drift, tightened by novelty, slows and stops

requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0,
        description: The vehicle must follow the centre of the lane}
  SR2: {kind: no_collision, max_wheels_off_road: 3,
        description: No collision (the vehicle stays on the road surface)}

signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01}, role: advisory,
            description: AR-filtered autoencoder reconstruction error of the camera frame}
  cte: {scale: far, cuts: {B1: 0.01, B2: 0.003, B3: 0.001},
        description: "|cross-track error| (m) from localization"}

vehicle: {stop_speed: 0.5}

actions:
  ease_off: {speed_limit: {target: 16.0, brake: 0.1, hold_throttle: 0.5},
             description: hold 16 m/s while the scene is unfamiliar}
  slow_down: {speed_limit: {target: 12.0, brake: 0.2, hold_throttle: 0.4},
              description: hold 12 m/s while the car drifts in an unfamiliar scene}

levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "cte >= B2"]}
    protects: [SR1]
    actions: [lane_departure_warning]
  - name: ease
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [lane_departure_warning, ease_off]
  - name: slow
    trigger: {all: ["novelty >= B2", "cte >= B1"]}
    protects: [SR1]
    actions: [lane_departure_warning, ease_off, slow_down]
  - name: stop
    trigger: {any: ["cte >= B3", {all: ["novelty >= B2", "cte >= B2"]}]}
    protects: [SR1, SR2]
    actions: [lane_departure_warning, ease_off, slow_down, emergency_brake, safe_disengagement]

timing: {warning_after: 5, recover_after: 25, fps: 50.0}
