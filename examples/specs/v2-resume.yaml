# Resuming the ADS after a stop (spec language v2, docs/spec-language.md "Resuming the ADS"):
# deepguard-aware's signals and levels, plus a `resume:` rule. Under weather that persists the
# camera's novelty stays above N for the rest of the run, so the re-engage at an all-nominal
# step (the rule without `resume:`) never comes and the car stays stopped. Here the human, or a
# fallback that drives the car back to the centre, may give control back once the decisive
# drift (cte) has been in band N, with no fault and nothing that demands a stop, for 50
# consecutive steps (1 s at 50 fps). The ADS then drives in `slow` (the highest level below the
# stop) and under a 10 m/s cap until every signal has been N for 25 steps; a drift at cte's top
# band, or at B2 under novelty, stops it again at once. Proved by `deepguard check`.
spec_version: 2
name: v2-resume
description: deepguard-aware, and the ADS resumes on calm drift under a 10 m/s cap

requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
  SR2: {kind: no_collision, max_wheels_off_road: 3}

signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01}, role: advisory}
  cte: {scale: far, cuts: {B1: 0.01, B2: 0.003, B3: 0.001}}

vehicle: {stop_speed: 0.5}

actions:
  ease_off: {speed_limit: {target: 16.0, brake: 0.1, hold_throttle: 0.5}}
  slow_down: {speed_limit: {target: 12.0, brake: 0.2, hold_throttle: 0.4}}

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
  after: 50                 # consecutive steps of evidence, the re-engage step included
  calm: [cte]               # the decisive signals that must be N (the default: all of them)
  speed_cap: {target: 10.0, brake: 0.2, hold_throttle: 0.3}   # while resumed

timing: {warning_after: 5, recover_after: 25, fps: 50.0}
