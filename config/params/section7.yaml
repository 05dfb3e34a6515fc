# The paper's section-7 (ADAMS co-simulation) set: another plant, K = 8 I, the cosine paths.
# T_m and K_G are not given for this plant: the section-6 values are taken (docs/model.md), the same
# numbers as section 6 (c_e = 7.0 N m/V; the actuators never saturate).
base: section6.yaml
name: section7
description: Paper section 7, ADAMS-Simulink co-simulation parameters
plant:
  J_kg_m2:
    - [8.37, 0.144, 0.0234]
    - [0.144, 5.87, 0.338]
    - [0.0234, 0.338, 8.44]
  J_w_kg_m2: [1.5, 1.5, 1.5]
trajectory:
  type: section7             # [cos 0.1257t, cos 0.0785t, -cos 0.1047t] rad
disturbance:
  - {type: paper_harmonic, amplitude_Nm: 0.03, frequency_rad_s: 0.03}
controller:
  K_N_m_s_per_rad: 8.0
  Gamma_gain: 3.0e+4
  s_gate_rad_s: 0.02
