# refused: key=imu_rate_hz rule=unknown parameter
# sensor_link_driver with config/sensor_link.yaml's values and one fault: a key the driver does not have.
/**/sensor_link_driver:
  ros__parameters:
    port: /dev/testbed_sensors        # udev symlink (see docs/hardware-setup.md); required
    baud: 250000                      # 2400 9600 19200 38400 57600 115200 230400 250000 500000 1000000
    frame_id: imu_link
    gyro_full_scale_dps: 250          # L3G4200D: 250, 500, 2000
    accel_range_g: 2                  # ADXL345: 2, 4, 8, 16
    accel_full_resolution: true       # 3.9 mg/LSB at every range
    mag_gain_lsb_per_gauss: 1090      # HMC5883L: 1370 1090 820 660 440 390 330 230
    # R_imu_link_chip, row-major: v_imu_link = R v_chip. GY-80 chips share the board axes.
    gyro_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    accel_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    mag_axes: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    mag_hard_iron_t: [0.0, 0.0, 0.0]  # from sensor_link.gy80.fit_hard_soft_iron
    mag_soft_iron: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    angular_velocity_stddev_rad_s: 0.0     # 0 = datasheet noise density x ENBW
    linear_acceleration_stddev_m_s2: 0.0   # 0 = datasheet 0.75/0.75/1.1 LSB rms
    magnetic_field_stddev_t: 0.0           # 0 = datasheet 2 mG floor + quantisation
    wheel_names: [wheel_x, wheel_y, wheel_z]
    wheel_directions: [1, 1, 1]       # encoder wiring: +1/-1 per wheel; required
    counts_per_revolution: 4096       # quadrature counts (x4) per revolution
    max_wheel_speed_rad_s: 700.0      # ~6700 rpm: spike bound
    max_wheel_accel_rad_s2: 2000.0    # spike bound (0 disables)
    encoder_margin_counts: 4
    velocity_window_s: 0.02
    gyro_bias_at_startup: true
    gyro_bias_window_s: 1.0
    gyro_bias_max_std_rad_s: 0.015
    hello_timeout_s: 3.0
    link_timeout_s: 0.5
    reconnect_backoff_initial_s: 0.2
    reconnect_backoff_max_s: 2.0
    diagnostics_period_s: 1.0
    stuck_samples: 200
    imu_rate_hz: 200.0
