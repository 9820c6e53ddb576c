# violates: reachability
# A spec with a design error the prover finds (issue 19): `failsafe`'s trigger can never
# hold (novelty >= B3 and novelty < B1) and only `fault_level` points at it, so the level is
# entered only when a monitor faults: dead in nominal driving, its edit never exercised on a
# real verdict. `deepguard check` exits 1 naming reachability ("level(s) failsafe unreachable
# from NOMINAL without a monitor fault"; a spec-level finding, without a trace).
spec_version: 2
name: broken-fault-only-level
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}, fault_band: N}
actions:
  call_driver: {handover: true}
fault_level: failsafe
levels:
  - name: caution
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: failsafe
    trigger: {all: ["novelty >= B3", "novelty < B1"]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              call_driver, safe_disengagement]
