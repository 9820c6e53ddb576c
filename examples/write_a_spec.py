"""Write a guard spec in YAML, validate it, and see a malformed one rejected with its line.

Run: ``python examples/write_a_spec.py``
"""

from deepguard.specs import SpecError, parse_spec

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
print("zones:", " < ".join(spec.bands.zones))

# Resolve FAR bands with a calibration's threshold function (here a stand-in: θ = 1 - FAR).
print("cut points:", spec.bands.resolve(lambda far: 1.0 - far).cuts)

try:
    parse_spec(SPEC.replace("B2: 0.01", "B2: 0.2"), source="highway-guard.yaml")
except SpecError as error:
    print("rejected as expected:", error)

# A key given twice is an error naming both lines (plain YAML would silently keep the last).
try:
    parse_spec(SPEC + "timing: {fault_band: N}\n", source="highway-guard.yaml")
except SpecError as error:
    print("rejected as expected:", error)
