# The traffic guard of the highway-env testbed (docs/highway.md; spec language v2). The radar's
# time-to-collision decides braking: under 3.5 s to the vehicle ahead the car brakes firmly
# (3 m/s²) until it has been calm for 1 s, under 2.5 s it brakes fully (6 m/s²: enough to stop
# from 25 m/s before a standing car, v / 2a = 2.1 s) and hands over. The camera autoencoder's
# novelty prepares: an unfamiliar view eases the car to 18 m/s, and with a TTC under 5 s or an
# offset over 0.7 m brakes it as if the TTC were short or the offset large. The lateral offset from localization decides
# lane keeping. Novelty is advisory (it never stops the car by itself); its cuts are
# false-alarm rates of the ADS's nominal drives, the TTC and offset cuts are physical
# (1/TTC in 1/s, |offset| in m). Proved by `deepguard check examples/specs/highway-traffic.yaml`.
spec_version: 2
name: highway-traffic
description: TTC decides braking, novelty prepares, lateral offset decides lane keeping

requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 1.0,
        description: "|lateral offset| from the centre of the car's lane below 1 m (its side stays in the lane)"}
  SR2: {kind: no_collision,
        description: no collision with another vehicle (highway-env's own `crashed`)}

signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01}, role: advisory,
            description: AR-filtered VAE reconstruction error of the rendered grayscale view}
  ttc: {scale: error, cuts: {B1: 0.2, B2: 0.286, B3: 0.4}, decides: [SR2],
        description: "1 / time-to-collision (1/s) to the vehicle ahead: TTC under 5, 3.5, 2.5 s"}
  offset: {scale: error, cuts: {B1: 0.7, B2: 0.8, B3: 0.9}, decides: [SR1], measures: SR1,
           description: "|lateral offset| (m) from the lane centre"}

vehicle: {stop_speed: 0.5}

actions:
  ease_off: {speed_limit: {target: 18.0, brake: 0.1, hold_throttle: 0.3},
             description: hold 18 m/s while the view is unfamiliar}
  firm_brake: {max_throttle: 0.0, min_brake: 0.5, description: "cut throttle, brake at 3 m/s²"}
  emergency_brake: {max_throttle: 0.0, min_brake: 1.0, description: "full brake, 6 m/s²"}

levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "ttc >= B1", "offset >= B1"]}
    protects: [SR1]
    actions: [lane_departure_warning]
  - name: ease
    trigger: "novelty >= B2"
    protects: [SR1, SR2]
    actions: [lane_departure_warning, ease_off]
  - name: brake
    trigger: {any: ["ttc >= B2", "offset >= B2", {all: ["novelty >= B2", "ttc >= B1"]},
                    {all: ["novelty >= B2", "offset >= B1"]}]}
    protects: [SR1, SR2]
    actions: [lane_departure_warning, ease_off, firm_brake]
  - name: stop
    trigger: {any: ["ttc >= B3", "offset >= B3"]}
    protects: [SR1, SR2]
    actions: [lane_departure_warning, ease_off, firm_brake, emergency_brake, safe_disengagement]

timing: {recover_after: 5, fps: 5.0}
