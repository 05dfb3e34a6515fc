# plant:=emulated (hardware in the loop without the hardware): the testbed_bringup node
# emulated_hardware runs the simulated plant behind a virtual Sabertooth 2x32 pair and a virtual
# sensor microcontroller on pseudo-terminals; the REAL sabertooth_driver and sensor_link_driver
# open them (graph.py gives both sides the same port paths). docs/hardware-setup.md, section
# "Hardware-in-the-loop without hardware".
# The plant section repeats config/sim_plant.yaml's Fig. 6 conditions (flat sim_plant names,
# validated by sim_plant.plant_schema; test/hil/test_emulated_config.py keeps them equal).
'/**/emulated_hardware':
  ros__parameters:
    plant:
      J_kg_m2: [0.4000, -0.0016, 0.0174,
                -0.0016, 3.3033, 0.0088,
                0.0174, 0.0088, 3.3687]
      J_w_kg_m2: [0.00172, 0.00172, 0.00172]
      T_m_s: [5.9935, 5.9935, 5.9935]
      K_G_rad_per_s_V: [28.053, 28.053, 28.053]
      e_max_V: 40.0                            # the Sabertooth clips first (battery_v below)
      damping: relative
    initial:
      euler_321_deg: [-5.0, 5.0, 0.0]          # [yaw, pitch, roll]
      omega_rad_s: [0.0, 0.0, 0.0]
      Omega_rad_s: [0.0, 0.0, 0.0]
    disturbance:
      harmonic:
        amplitude_Nm: [0.03, 0.03, -0.03]
        frequency_rad_s: 0.03
        phase_rad: [0.0, -1.5707963267948966, 0.0]
      constant_Nm: [0.0, 0.0, 0.0]
      cm_offset:
        mass_kg: 0.0
        r_cm_m: [0.0, 0.0, 0.0]
        g_m_s2: 9.80665
    control_rate_hz: 100.0
    substeps: 10                               # 5 RK4 steps per 5 ms IMU period
    diagnostics_period_s: 1.0
    sensors:
      noise: true                              # GY-80 bias, drift, noise (sim_plant.sensors)
      seed: 0
      imu_rate_hz: 200.0                       # = the firmware's IMU/encoder rate (hello)
    # the emulated hardware
    battery_v: 33.6                            # 8S LiPo full; the 2x32 takes at most 33.6 V
    describe_timeout_s: 0.1                    # DEScribe Serial Timeout (docs/hardware-setup.md, 3)
    sabertooth_replies: true                   # S2 wired: battery read-back for compensation
    pace_sabertooth_at_baud: true
    hold_until_command: true                   # clamped until the first non-zero voltage
    max_catch_up_s: 0.25
    truth_decimation: 2                        # ground truth and applied voltage every 2nd
    #                                            IMU sample (= the control rate)
    fault:
      corrupt_frames: 10
      drop_frames: 10
      encoder_spike_factor: 100.0
      stuck_sensor: gyro
# Overrides of the drivers' and the controller's files for the emulated graph (graph.py passes
# this file after theirs; the ports are set by graph.py).
'/**/sabertooth_driver':
  ros__parameters:
    voltage_limit_v: 33.6    # the Fig. 6 manoeuvre needs ~27 V of back-EMF at 770 rad/s: with
    #                          the bench limit of 12 V (or a 24 V battery) the loop cannot track
'/**/sensor_link_driver':
  ros__parameters:
    max_wheel_speed_rad_s: 1150.0   # spike bound above the wheels' no-load speed at 40 V
    #                                 (1122 rad/s); the bench's 700 rad/s rejects the real
    #                                 samples of Fig. 6's 770 rad/s as spikes
'/**/attitude_controller':
  ros__parameters:
    auto_arm: true           # the emulated demo / test arms itself once the inputs are valid
    input_timeout_s: 0.3     # five processes and two ptys share the PC: scheduling stalls
    #                          longer than 0.1 s happen and would latch a stale-input fault
