name: fig6_gy80
description: Fig. 6 conditions tuned for GY-80 rate noise (boundary layer 0.04 rad/s, decorrelated regressor)
base: fig6.yaml
controller:
  phi_rad_s: 0.04                # the paper's 0.02 amplifies the gyro's 3.7e-3 rad/s noise into
  #                                ~13 V of voltage noise, eating the 13 V left above the wheels'
  #                                back-EMF at 770 rad/s: the drivers clip 10-20 % of the time
  decorrelated_regressor: true   # Y_{k-1}^T s_k: no noise-variance bias in J_hat (docs/model.md)
