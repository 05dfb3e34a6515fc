# The simulated plant node (sim_plant.nodes.plant_node, console script `plant`) under the
# paper's Fig. 6 conditions: section-6 plant, initial attitude yaw -5 deg, pitch 5 deg, roll 0
# (3-2-1), at rest, the paper's harmonic disturbance
# [0.03 cos 0.03t, 0.03 sin 0.03t, -0.03 cos 0.03t] N m, 100 Hz control, 5 RK4 sub-steps.
# Run: plant --ros-args --params-file config/sim_plant.yaml [-p time_mode:=realtime ...]
# Every name, default, range and description: sim_plant/plant_schema.py (ros2 param describe).
'/**/sim_plant':
  ros__parameters:
    plant:
      # total (locked-rotor) inertia of body and rotors, 3x3 row-major
      J_kg_m2: [0.4000, -0.0016, 0.0174,
                -0.0016, 3.3033, 0.0088,
                0.0174, 0.0088, 3.3687]
      J_w_kg_m2: [0.00172, 0.00172, 0.00172]   # axial rotor inertias
      T_m_s: [5.9935, 5.9935, 5.9935]          # motor time constants (Eq. 29)
      K_G_rad_per_s_V: [28.053, 28.053, 28.053]  # motor gains (Eq. 29)
      e_max_V: 40.0                            # |e_a| limit of the drivers
      damping: relative                        # erratum E8 (absolute: Eq. 31 as printed)
    initial:
      euler_321_deg: [-5.0, 5.0, 0.0]          # [yaw, pitch, roll]; or q_wxyz: [w, x, y, z]
      omega_rad_s: [0.0, 0.0, 0.0]
      Omega_rad_s: [0.0, 0.0, 0.0]
    disturbance:
      harmonic:                                # a_i cos(w t + phase_i); all-zero a: none
        amplitude_Nm: [0.03, 0.03, -0.03]
        frequency_rad_s: 0.03
        phase_rad: [0.0, -1.5707963267948966, 0.0]
      constant_Nm: [0.0, 0.0, 0.0]
      cm_offset:                               # gravity torque r_cm x (m g_body); 0 kg: none
        mass_kg: 0.0
        r_cm_m: [0.0, 0.0, 0.0]
        g_m_s2: 9.80665
    control_rate_hz: 100.0
    substeps: 5
    time_mode: lockstep                        # lockstep | realtime
    command_timeout_s: 0.1                     # realtime: 0 V after this (wall), like the
    #                                            Sabertooth serial timeout
    duration_s: 0.0                            # 0: run forever
    publish_clock: true
    diagnostics_period_s: 1.0
    lockstep:
      start_grace_s: 0.3
      resend_period_s: 0.5
      wait_for_subscribers: ""                 # e.g. "attitude/ground_truth" for a recorder
    sensors:
      noise: true
      seed: 0
      imu_rate_hz: 0.0                         # 0: = control_rate_hz; else an integer multiple
      encoder_counts_per_rev: 4096
      encoder_quantisation: true
      encoder_spike_probability: 0.0
      publish_imu_data: true                   # imu/data from the truth (no estimator)
      imu_data_orientation_noise_rad: 0.0
      mag_wheel_coupling_scale: 0.0            # 1: the motors swamp the magnetometer at ~12 V
