name: fig4
description: SMC, unknown inertia (J_hat = 10 J), no disturbance (paper Fig. 4)
base: ../params/section6.yaml
controller: {type: smc, inertia_guess_scale: 10.0}
