name: fig1
description: SMC, known inertia, no disturbance (paper Fig. 1)
base: ../params/section6.yaml
controller: {type: smc}
