# The paper's section-6 simulation set (Figs. 1-6), SI units in every key.
# Values the paper leaves open are those of docs/model.md ("Parameters"); every one can be
# overridden in a scenario file (mappings merge key by key, lists replace).
name: section6
description: Paper section 6, simulation parameters
simulation:
  duration_s: 100.0          # run length
  control_rate_hz: 100.0     # controller rate, zero-order hold on the voltages
  substeps: 5                # RK4 sub-steps per control period (2 ms)
  transient_s: 20.0          # RMS "after transient" window starts here
plant:
  J_kg_m2:                   # total (locked-rotor) inertia of body + rotors
    - [0.4000, -0.0016, 0.0174]
    - [-0.0016, 3.3033, 0.0088]
    - [0.0174, 0.0088, 3.3687]
  J_w_kg_m2: [0.00172, 0.00172, 0.00172]   # axial rotor inertias
  T_m_s: 5.9935              # motor time constant (Eq. 29)
  K_G_rad_per_s_V: 28.053    # motor gain (Eq. 29)
  e_max_V: 40.0              # |e_a| limit of the drivers
  damping: relative          # back-EMF on the rotor speed relative to the body (erratum E8)
initial_state:
  attitude: {yaw_deg: -5.0, pitch_deg: 5.0, roll_deg: 0.0}   # [psi theta phi](0), 3-2-1
  omega_rad_s: [0.0, 0.0, 0.0]
  Omega_rad_s: [0.0, 0.0, 0.0]
disturbance: []              # scenarios with a disturbance add the paper's harmonic torque
trajectory:
  type: section6             # [psi theta phi] = [sin 0.1257t, cos 0.0785t, -sin 0.1047t] rad
controller:
  type: smc
  inertia_guess_scale: 1.0   # J_hat(0) = scale * J (known inertia = 1)
  lambda_per_s: 1.0          # q_A = [-lambda, 0, 0, 0]
  K_N_m_s_per_rad: 4.0       # K = 4 I
  P_N_m: 0.5                 # P = 0.5 I
  phi_rad_s: 0.02            # boundary layer of sat(s/phi)
  switching: sat
  Gamma_gain: 3.0e+5          # Gamma = gain * diag(weights)
  Gamma_weights: [1.0, 0.01, 0.01, 1.0, 0.01, 1.0]
  Gamma1_per_s: 20.0         # Gamma1 = 20 I
  s_gate_rad_s: 0.1          # adapt only while max|s_i| <= s_gate
  freeze_on_saturation: true
  min_diag_fraction: 0.01    # projection: diag(J_hat_b) >= 1 % of its initial guess
  K_p_N_m: 8.0               # PD baseline gains (type: pd)
  K_d_N_m_s_per_rad: 8.0
