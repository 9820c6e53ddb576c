# A small campaign for a first look (about 10 minutes on 2 cores): DAVE-2, VAE, fog and rain.
name: small
ads: [dave2]
detectors: [vae]
anomalies:
  - {kind: fog, intensity: 1.0}
  - {kind: rain, intensity: 1.0}
test_tracks: [1000, 1001]
steps: 600
