name: fig2
description: SMC, known inertia, harmonic disturbance (paper Fig. 2)
base: ../params/section6.yaml
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller: {type: smc}
