# violates: measured_cuts
# A spec with a design error the prover finds (issue 19): `cte` measures SR1 (|cross-track
# error| in metres) but its stop cut B3 = 3.5 m lies beyond SR1's 3.0 m limit, so the car is
# braked only after it has already left its lane. `deepguard check` exits 1 naming
# measured_cuts (a spec-level finding, without a trace).
spec_version: 2
name: broken-cut-beyond-limit
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 3.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059}, role: advisory}
  cte: {scale: error, cuts: {B1: 1.0, B2: 2.0, B3: 3.5}, measures: SR1,
        description: "|cross-track error| (m) from localization"}
levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "cte >= B1"]}
    protects: [SR1]
    actions: [lane_departure_warning]
  - name: slow
    trigger: {any: ["novelty >= B2", "cte >= B2"]}
    protects: [SR1]
    actions: [lane_departure_warning, speed_reduction]
  - name: stop
    trigger: "cte >= B3"
    protects: [SR1, SR2]
    actions: [lane_departure_warning, speed_reduction, emergency_brake, safe_disengagement]
