rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    testbed.controller_params: "auto_arm: true\ncontrol_rate_hz: 100.0\ncontroller.Gamma1_per_s:
      [20.0, 20.0, 20.0]\ncontroller.Gamma_gain: 1.0\ncontroller.Gamma_weights: [300000.0,
      3000.0, 3000.0, 300000.0, 3000.0, 300000.0]\ncontroller.J_hat0_kg_m2: [0.4,
      -0.0016, 0.0174, -0.0016, 3.3033, 0.0088, 0.0174, 0.0088,\n  3.3687]\ncontroller.J_w_kg_m2:
      [0.00172, 0.00172, 0.00172]\ncontroller.K_G_rad_per_s_V: [28.053, 28.053, 28.053]\n\
      controller.K_N_m_s_per_rad: [4.0, 4.0, 4.0]\ncontroller.K_d_N_m_s_per_rad: [8.0,
      8.0, 8.0]\ncontroller.K_p_N_m: [8.0, 8.0, 8.0]\ncontroller.P_N_m: [0.5, 0.5,
      0.5]\ncontroller.T_m_s: [5.9935, 5.9935, 5.9935]\ncontroller.damping: relative\n\
      controller.decorrelated_regressor: false\ncontroller.disturbance_estimation:
      true\ncontroller.e_max_V: 40.0\ncontroller.equivalent_acceleration: exact\n\
      controller.freeze_on_saturation: true\ncontroller.lambda_per_s: 1.0\ncontroller.min_diag_fraction:
      0.01\ncontroller.phi_rad_s: 0.02\ncontroller.s_gate_rad_s: 0.1\ncontroller.switching:
      sat\ncontroller.type: smc\ntrajectory.type: section6\n"
    testbed.e_max_V: '40.0'
    testbed.period_s: '0.01'
    testbed.scenario: fig1
    testbed.seed: '0'
    testbed.sensors: ideal
    testbed.time_mode: lockstep
    testbed.transient_s: '4.0'
  duration:
    nanoseconds: 1359898078
  files:
  - duration:
      nanoseconds: 1359898078
    message_count: 8010
    path: smc_fig1_bag.mcap
    starting_time:
      nanoseconds_since_epoch: 1797171131723326359
  message_count: 8010
  relative_file_paths:
  - smc_fig1_bag.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1797171131723326359
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 801
    topic_metadata:
      name: /imu/data
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 801
    topic_metadata:
      name: /wheels/state
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: best_effort
      serialization_format: cdr
      type: sensor_msgs/msg/JointState
      type_description_hash: 
        RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e
  - message_count: 801
    topic_metadata:
      name: /wheels/voltage_cmd
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 801
    topic_metadata:
      name: /attitude/reference
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: trajectory_msgs/msg/MultiDOFJointTrajectory
      type_description_hash: 
        RIHS01_3a18fd095292a65cfde8833c72985a30af981f3ec44494655c6267262b443a4a
  - message_count: 801
    topic_metadata:
      name: /attitude/ground_truth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 801
    topic_metadata:
      name: /controller/voltage
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 801
    topic_metadata:
      name: /controller/sliding_surface
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 801
    topic_metadata:
      name: /controller/inertia_estimate
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: std_msgs/msg/Float64MultiArray
      type_description_hash: 
        RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f
  - message_count: 801
    topic_metadata:
      name: /controller/disturbance_estimate
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 801
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  version: 9
