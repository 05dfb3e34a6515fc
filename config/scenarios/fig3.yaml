name: fig3
description: SMC with disturbance estimation and compensation, known inertia (paper Fig. 3)
base: ../params/section6.yaml
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller: {type: smc_disturbance}
