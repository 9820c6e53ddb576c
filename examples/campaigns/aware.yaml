# Issue 12's campaign: the paper's guard and the combined guard (specs/deepguard-aware.yaml)
# side by side on all three ADS, with the VAE (the paper's best detector) and DeepRoad scored
# beside DeepGuard and SelfOracle; fog, rain, snow and night at three intensities with 500
# steps (10 s) of exposure at the final intensity, on three unseen tracks plus nominal runs.
# Run: deepguard evaluate --campaign examples/campaigns/aware.yaml --workers 2   (resumable)
name: aware
ads: [dave2, epoch, chauffeur]
detectors: [vae]
deeproad: true
guards: [deepguard-calibrated, deepguard-aware]
anomalies:
  - {kind: fog, intensity: 0.5}
  - {kind: fog, intensity: 0.75}
  - {kind: fog, intensity: 1.0}
  - {kind: rain, intensity: 0.5}
  - {kind: rain, intensity: 0.75}
  - {kind: rain, intensity: 1.0}
  - {kind: snow, intensity: 0.5}
  - {kind: snow, intensity: 0.75}
  - {kind: snow, intensity: 1.0}
  - {kind: night, intensity: 0.5}
  - {kind: night, intensity: 0.75}
  - {kind: night, intensity: 1.0}
test_tracks: [1000, 1001, 1002]
steps: 900
