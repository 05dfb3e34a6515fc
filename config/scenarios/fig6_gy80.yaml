name: fig6_gy80
description: Fig. 6 conditions tuned for GY-80 rate noise and loop delay (K = 8, P = 0.2, phi = 0.05, Gamma1 = 5, decorrelated regressor)
base: fig6.yaml
controller:
  # The paper's K = 4, P = 0.5, phi = 0.02 put 29 N m s/rad on the sliding variable: the gyro's
  # 3.7e-3 rad/s noise becomes ~13 V of voltage noise, eating the headroom left above the
  # wheels' back-EMF (27 V at 770 rad/s), and the drivers clip often.
  K_N_m_s_per_rad: 8.0           # more linear stiffness ...
  P_N_m: 0.2                     # ... less switching gain (P < the 0.32 N m a wheel can give)
  phi_rad_s: 0.05                # gain on s: K + P/phi = 12 N m s/rad
  Gamma1_per_s: 5.0              # less of the rate noise integrated into tau_hat (paper: 20)
  decorrelated_regressor: true   # Y_{k-1}^T s_k: no noise-variance bias in J_hat (docs/model.md)
