# Controller node parameters: the paper's Fig. 6 conditions (section-6 plant model, adaptive
# sliding with J_hat(0) = 10 J, both estimators), units in every name, tuned for real sensors
# (config/scenarios/fig6_gy80.yaml): K = 8, P = 0.2, boundary layer 0.05 rad/s (paper: 4, 0.5,
# 0.02), Gamma1 = 5 instead of 20 and the decorrelated regressor, because the GY-80's rate
# noise otherwise saturates the drivers
# and biases J_hat (docs/model.md, section Sensor noise).
# ros2 run attitude_control controller --ros-args --params-file config/controller.yaml
'/**/attitude_controller':
  ros__parameters:
    control_rate_hz: 100.0
    input_timeout_s: 0.1
    wheel_speed_limit_rad_s: 1100.0      # no-load speed at 40 V is 1122 rad/s
    auto_arm: false                      # the sim launch sets it true; hardware: call controller/arm
    quaternion_norm_tolerance: 0.001
    imu_frame_ids: [imu_link, base_link]
    timer_lead_s: 0.0003                 # steady clock: wake 0.3 ms early, busy-wait to the deadline
    realtime_priority: 50                # SCHED_FIFO for the control thread; without rtprio rights
                                         # (limits.conf) a warning and normal scheduling
    controller:
      type: adaptive_sliding
      lambda_per_s: 1.0
      K_N_m_s_per_rad: [8.0, 8.0, 8.0]
      P_N_m: [0.2, 0.2, 0.2]
      phi_rad_s: 0.05
      switching: sat
      equivalent_acceleration: exact
      J_hat0_kg_m2: [4.0, -0.016, 0.174, -0.016, 33.033, 0.088, 0.174, 0.088, 33.687]   # 10 J
      J_w_kg_m2: [0.00172, 0.00172, 0.00172]
      T_m_s: [5.9935, 5.9935, 5.9935]
      K_G_rad_per_s_V: [28.053, 28.053, 28.053]
      e_max_V: 40.0
      damping: relative
      Gamma_gain: 300000.0
      Gamma_weights: [1.0, 0.01, 0.01, 1.0, 0.01, 1.0]
      Gamma1_per_s: [5.0, 5.0, 5.0]
      s_gate_rad_s: 0.1
      freeze_on_saturation: true
      min_diag_fraction: 0.01
      disturbance_estimation: true
      decorrelated_regressor: true
      K_p_N_m: [8.0, 8.0, 8.0]
      K_d_N_m_s_per_rad: [8.0, 8.0, 8.0]
    trajectory:
      type: section6
