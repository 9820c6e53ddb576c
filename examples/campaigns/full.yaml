# The full matrix of the paper's Tables 4-5 on the embedded testbed:
# every ADS x every detector (+ DeepRoad) x four anomalies at two intensities x four unseen tracks
# (plus a nominal run per track), unguarded and guarded by every detector's DeepGuard monitor.
# Run: deepguard evaluate --campaign examples/campaigns/full.yaml   (resumable)
name: full
ads: [dave2, epoch, chauffeur]
detectors: [sae, dae, denoising, vae, cae, lstm]
deeproad: true
anomalies:
  - {kind: fog, intensity: 1.0}
  - {kind: rain, intensity: 1.0}
  - {kind: snow, intensity: 1.0}
  - {kind: night, intensity: 1.0}
  - {kind: fog, intensity: 0.5}
  - {kind: rain, intensity: 0.5}
  - {kind: snow, intensity: 0.5}
  - {kind: night, intensity: 0.5}
train_tracks: [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]
test_tracks: [1000, 1001, 1002, 1003]
steps: 600
threshold_far: 0.05
guarded: true
