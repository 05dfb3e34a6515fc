name: section7_unknown_inertia
description: Section 7 plant with J_hat(0) = 10 J (harder than the paper states; see docs/model.md)
base: ../params/section7.yaml
controller: {type: adaptive_sliding, inertia_guess_scale: 10.0}
