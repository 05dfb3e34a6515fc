name: fig6_pd
description: Quaternion PD baseline (gyroscopic + feed-forward) under the Fig. 6 conditions
base: ../params/section6.yaml
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller: {type: pd, inertia_guess_scale: 10.0}
