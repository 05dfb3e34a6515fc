name: fig6
description: Adaptive-sliding, J_hat(0) = 10 J, harmonic disturbance, both estimators (paper Fig. 6)
base: ../params/section6.yaml
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller: {type: adaptive_sliding, inertia_guess_scale: 10.0}
