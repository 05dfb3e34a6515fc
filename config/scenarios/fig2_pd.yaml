name: fig2_pd
description: Quaternion PD baseline under the Fig. 2 conditions (known inertia, disturbance)
base: ../params/section6.yaml
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller: {type: pd}
