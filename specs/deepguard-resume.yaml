# DeepGuard-resume: deepguard-aware (docs/aware-guard.md) that gives control back to the ADS on
# the ADS's own evidence (spec language v2, docs/spec-language.md "Resuming the ADS"). Under
# weather that persists, the camera's novelty stays above N for the rest of the run: after a
# stop, deepguard-aware's re-engage at an all-nominal step never comes and the human drives to
# the end. Here, while the human drives, the ADS keeps computing its command (shadow mode); the
# `reference` signal compares that command with a pure-pursuit reference on the lane-level map
# at the car's localized pose (docs/signals.md §3.3). Once the drift (`cte`, decisive) and the
# ADS's disagreement with the map (`reference`, advisory) have both been in band N for 100
# consecutive steps (2 s at 50 fps), with no fault and nothing that demands a stop, the human
# may give control back: the ADS drives in `slow` under a 10 m/s cap until every signal has been
# N for 25 steps, and a drift at cte's top band (or at B2 under novelty) stops it again at once.
# Every cut point is a false-alarm rate of the ADS's own nominal driving; the reference's is
# placed by the tail that fits its nominal scores (`tail: auto`: the Gamma where it fits, else
# peaks over threshold). Proved by `deepguard check specs/deepguard-resume.yaml`.
spec_version: 2
name: deepguard-resume
description: deepguard-aware, and the ADS resumes once its own commands agree with the map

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
  reference: {scale: far, tail: auto, cuts: {B1: 0.003}, role: advisory,
              description: "|ADS steering - pure pursuit on the map|, the ADS in shadow mode while the human drives"}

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

resume:
  after: 100                # consecutive steps of evidence (2 s), the re-engage step included
  calm: [cte, reference]    # the drift and the ADS's shadow commands against the map
  speed_cap: {target: 10.0, brake: 0.2, hold_throttle: 0.3}

timing: {warning_after: 5, recover_after: 25, fps: 50.0}
