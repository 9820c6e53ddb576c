# Issue 22's campaign: the trade-off of each guard as a frontier, on tracks never used in design
# (1100, 1101: not the training tracks 1-10, not the calibration tracks 500-502, not the demo's
# or the earlier campaigns' 1000-1003). The paper guard, the combined guard `deepguard-aware`
# and `deepguard-resume` (deepguard-aware that gives control back on the ADS's own evidence,
# specs/deepguard-resume.yaml) side by side with SelfOracle and DeepRoad in the survival rows;
# the two survival-aware guards also at FAR cuts x0.25, x2 and x4 on track 1100's runs.
# Run: deepguard evaluate --campaign examples/campaigns/frontier.yaml --workers 2   (resumable)
name: frontier
ads: [dave2, epoch, chauffeur]
detectors: [vae]
deeproad: true
guards: [deepguard-calibrated, deepguard-aware, deepguard-resume]
anomalies:
  - {kind: fog, intensity: 0.75}
  - {kind: fog, intensity: 1.0}
  - {kind: rain, intensity: 0.75}
  - {kind: rain, intensity: 1.0}
  - {kind: snow, intensity: 0.75}
  - {kind: snow, intensity: 1.0}
  - {kind: night, intensity: 0.75}
  - {kind: night, intensity: 1.0}
test_tracks: [1100, 1101]
steps: 700
survival_signals: [cte, drift_rate, heading]
frontier:
  points: [0.25, 2, 4]
  guards: [deepguard-aware, deepguard-resume]
  tracks: [1100]
