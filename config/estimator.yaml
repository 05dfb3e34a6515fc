# Attitude estimator (MEKF with gyro-bias estimation): attitude_control estimator node.
# Run: estimator --ros-args --params-file config/estimator.yaml
#  (or python -m attitude_control.nodes.estimator_node --ros-args --params-file ...).
# Filter and tuning: docs/estimation.md. All parameters are read-only (set at start-up).
# Every name, unit, range and default: attitude_control/estimation/estimator_schema.py (SCHEMA;
# ros2 param describe). An unknown or misspelt key, a section that does not match the node or
# a value out of its range refuses the start, naming this file, the key and the rule.
# Floats are written as floats (1.0, not 1), as in every parameter file of the suite.
'/**/estimator':
  ros__parameters:
    frame_id: imu_link
    # L3G4200D (+-250 dps): rate noise density 0.03 dps/sqrt(Hz) at 50 Hz bandwidth
    gyro_noise_density_dps_sqrtHz: 0.03
    gyro_bandwidth_Hz: 50.0
    gyro_bias_rw_dps_s_sqrtHz: 0.002     # bias drift (random walk) the filter tracks
    # input plausibility: a sample beyond these (per component), non-finite, or stamped back
    # or jumping ahead is never given to the filter (counted, diagnostics ERROR while it lasts)
    gyro_max_rad_s: 20.0                 # rad/s (the filter also drops a gyro norm above it)
    accel_max_m_s2: 160.0                # m/s^2: 16 g, the ADXL345's largest range
    mag_max_T: 0.001                     # T: Earth ~5e-5 T; HMC5883L saturates at 8.1e-4 T
    stamp_jump_max_s: 1.0                # s: largest step of a topic's stamp over its last
    # unit-vector noise: ADXL345 1.1 LSB x 3.9 mg ~ 4.3 mrad; HMC5883L 2 mG / 0.47 G ~ 4.2 mrad
    accel_noise_rad: 0.005
    mag_noise_rad: 0.005
    # gates: chi-square on NIS (3 dof, p = 0.999) and relative norm tolerances
    accel_gate_chi2: 16.27
    mag_gate_chi2: 16.27
    accel_norm_tol: 0.05
    mag_norm_tol: 0.10
    gravity_m_s2: 9.80665
    # lab frame: z up, x along the horizontal part of the local field (TRIAD at start-up)
    mag_reference_lab_t: [2.2e-5, 0.0, -4.2e-5]
    mag_reference_from_startup: true     # measure inclination and |B| from the first pairs
    startup_samples: 100
    init_attitude_sigma_deg: 2.0
    init_bias_sigma_dps: 5.0             # zero-rate level is +-10 dps typical
    max_gap_s: 0.5
    diagnostics_period_s: 1.0
    input_timeout_s: 1.0
