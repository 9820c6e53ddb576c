"""Write a guard spec in YAML, validate it, and see a malformed one rejected with its line;
then a v2 spec (two signals, a speed zone), in YAML text and as Python data.

Run: ``python examples/write_a_spec.py``
"""

import yaml

from deepguard.specs import SpecError, SpecV2, parse_spec

SPEC = """
name: highway-guard
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 1.5}
  SR2: {kind: no_collision}
bands: {scale: far, B1: 0.05, B2: 0.01, B3: 0.001}   # false-alarm rates, calibrated later
levels:
  L1: {trigger: B1, protects: [SR1], actions: [self_healing, lane_departure_warning]}
  L2: {trigger: B2, protects: [SR1, SR2],
       actions: [self_healing, lane_departure_warning, speed_reduction]}
  L3: {trigger: B3, protects: [SR1, SR2],
       actions: [self_healing, lane_departure_warning, speed_reduction, emergency_brake,
                 safe_disengagement]}
actions:
  speed_reduction: {max_throttle: 0.2}
timing: {warning_after: 10, recover_after: 50, stop_speed: 0.3, fault_band: B3, fps: 20}
"""

spec = parse_spec(SPEC, source="highway-guard.yaml")
print(f"valid spec {spec.name!r}, sha256 {spec.sha256()[:16]}")
print("zones:", " < ".join(spec.signals["novelty"].zones))

# Resolve FAR bands with a calibration's threshold function (here a stand-in: θ = 1 - FAR).
print("cut points:", spec.signals["novelty"].resolve(lambda far: 1.0 - far).cuts)

try:
    parse_spec(SPEC.replace("B2: 0.01", "B2: 0.2"), source="highway-guard.yaml")
except SpecError as error:
    print("rejected as expected:", error)

# A key given twice is an error naming both lines (plain YAML would silently keep the last).
try:
    parse_spec(SPEC + "timing: {fault_band: N}\n", source="highway-guard.yaml")
except SpecError as error:
    print("rejected as expected:", error)

# -- spec language v2: several signals, speed zones, any number of levels ----------------------
# A v2 spec (``spec_version: 2``) names its signals, each with its own cut points; a level's
# trigger is a condition over signal bands and the speed (docs/spec-language.md).
SPEC_V2 = """
spec_version: 2
name: camera-and-drift
requirements:
  SR1: {kind: lane_keeping, max_cross_track_error: 1.5}
  SR2: {kind: no_collision}
signals:
  novelty: {scale: far, cuts: {B1: 0.05, B2: 0.01}, description: camera autoencoder}
  drift: {scale: error, cuts: {HIGH: 0.4}, description: "lateral drift (m), vehicle state"}
vehicle: {stop_speed: 0.3, speed_cuts: [15.0]}
levels:
  - name: caution
    trigger: {any: ["novelty >= B1", "drift >= HIGH"]}
    protects: [SR1]
    actions: [self_healing, lane_departure_warning]
  - name: stop
    trigger: {any: ["novelty >= B2", {all: ["drift >= HIGH", "speed > 15"]}]}
    protects: [SR1, SR2]
    actions: [self_healing, lane_departure_warning, emergency_brake, safe_disengagement]
timing: {warning_after: 5, recover_after: 40}
"""

spec_v2 = parse_spec(SPEC_V2, source="camera-and-drift.yaml")
print(f"\nvalid v2 spec {spec_v2.name!r}: signals {', '.join(spec_v2.signal_names)}")
for name, signal in spec_v2.signals.items():
    print(f"  {name} ({signal.scale}): zones {' < '.join(signal.zones)}")
print("speed cut points (stop speed first):", spec_v2.speed_cuts)
# A far-scale signal is resolved by its own calibration (stand-in: θ = 1 - FAR again).
print("novelty cut points:", spec_v2.signals["novelty"].resolve(lambda far: 1.0 - far).cuts)

# The same spec written in Python: a plain dict validated by the model (what a tool generating
# specs would do); it is the same spec, so it has the same sha256.
document = yaml.safe_load(SPEC_V2)
print("from Python:", SpecV2.model_validate(document).sha256() == spec_v2.sha256())

# Errors name the field and the line: a trigger on a band the signal does not have.
try:
    parse_spec(SPEC_V2.replace('"drift >= HIGH", "sp', '"drift >= B3", "sp'), source="v2.yaml")
except SpecError as error:
    print("rejected as expected:", error)
