name: fig5
description: Adaptive-sliding, unknown inertia (J_hat(0) = 10 J), no disturbance (paper Fig. 5)
base: ../params/section6.yaml
controller: {type: adaptive_sliding, inertia_guess_scale: 10.0, disturbance_estimation: false}
