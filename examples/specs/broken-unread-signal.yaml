# violates: decisive_signals
# A spec with a design error the prover finds (issue 19): `uncertainty` is declared, and
# decisive by default, but no trigger reads it, so the ADS reporting its top uncertainty band
# changes nothing and the car drives on at full throttle. Every trigger is monotone and every
# level restricts, which is why the catalogue before issue 19 certified it. `deepguard check`
# exits 1 naming decisive_signals with the trace
# NOMINAL --novelty=N uncertainty=B3--> NOMINAL [identity]
# (declaring the signal `role: advisory` says it must never stop the car, and then proves).
spec_version: 2
name: broken-unread-signal
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 2.0}
  SR2: {kind: no_collision}
signals:
  novelty: {cuts: {B1: 0.05, B2: 0.059, B3: 0.069}}
  uncertainty: {cuts: {B1: 0.2, B2: 0.35, B3: 0.6}}
levels:
  - name: caution
    trigger: "novelty >= B1"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: slow
    trigger: "novelty >= B2"
    protects: [SR1]
    actions: [self_healing, lane_departure_warning, speed_reduction]
  - name: stop
    trigger: "novelty >= B3"
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
              safe_disengagement]
