name: section7
description: Section 7 plant and cosine paths, adaptive-sliding with J_hat(0) = J, disturbance
base: ../params/section7.yaml
controller: {type: adaptive_sliding, inertia_guess_scale: 1.0}
