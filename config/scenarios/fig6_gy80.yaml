name: fig6_gy80
description: Fig. 6 conditions tuned for GY-80 rate noise (boundary layer 0.05 rad/s, Gamma1 = 5, decorrelated regressor)
base: fig6.yaml
controller:
  phi_rad_s: 0.05                # the paper's 0.02 amplifies the gyro's 3.7e-3 rad/s noise into
  #                                ~13 V of voltage noise, eating the 13 V left above the wheels'
  #                                back-EMF at 770 rad/s: the drivers clip 10-20 % of the time
  Gamma1_per_s: 5.0              # less of the rate noise integrated into tau_hat (paper: 20)
  decorrelated_regressor: true   # Y_{k-1}^T s_k: no noise-variance bias in J_hat (docs/model.md)
