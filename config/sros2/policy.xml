<?xml version="1.0" encoding="UTF-8"?>
<!--
  SROS2 access-control policy of the testbed graph (format: SROS2 policy version 0.2.0).

  One enclave per node, /testbed/<node name>, granting exactly the topics the node publishes
  and subscribes and the services it offers (no node of the suite calls a service), plus what
  every rclpy node needs: /rosout and /parameter_events (publish), its parameter services and
  ~/get_type_description (reply). /clock is granted to the controller and the estimator for
  simulated runs (use_sim_time); the sim_plant enclave is only needed for those.
  The operator enclave is for the ros2 command line on the lab PC (nodes named _ros2cli_*):
  the e-stop, the controller and e-stop services, parameters, and reading every topic. It is
  the only enclave that may publish estop; only attitude_controller may publish
  wheels/voltage_cmd.

  Names: relative names resolve in the root namespace (ns="/"); for a testbed launched with
  namespace:=tb2 set ns="/tb2" in every profile. "~/x" is the node's private name /<node>/x.
  Usage and limits: config/sros2/README.md and docs/safety.md ("SROS2 on the lab PC").
-->
<policy version="0.2.0">
  <enclaves>
    <!-- the controller (attitude_control: controller) -->
    <enclave path="/testbed/attitude_controller">
      <profiles>
        <profile ns="/" node="attitude_controller">
          <topics publish="ALLOW">
            <topic>wheels/voltage_cmd</topic>
            <topic>attitude/reference</topic>
            <topic>controller/sliding_surface</topic>
            <topic>controller/attitude_error</topic>
            <topic>controller/inertia_estimate</topic>
            <topic>controller/disturbance_estimate</topic>
            <topic>controller/voltage</topic>
            <topic>controller/status</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>imu/data</topic>
            <topic>wheels/state</topic>
            <topic>estop</topic>
            <topic>/clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/reset_estop</service>
            <service>controller/arm</service>
            <service>controller/reset_estimates</service>
            <service>controller/restart_trajectory</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the attitude estimator (attitude_control: estimator) -->
    <enclave path="/testbed/estimator">
      <profiles>
        <profile ns="/" node="estimator">
          <topics publish="ALLOW">
            <topic>imu/data</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>imu/data_raw</topic>
            <topic>imu/mag</topic>
            <topic>/clock</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the motor driver (testbed_drivers: sabertooth_driver) -->
    <enclave path="/testbed/sabertooth_driver">
      <profiles>
        <profile ns="/" node="sabertooth_driver">
          <topics publish="ALLOW">
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wheels/voltage_cmd</topic>
            <topic>estop</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/reset_estop</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the IMU and encoder driver (testbed_drivers: sensor_link_driver) -->
    <enclave path="/testbed/sensor_link_driver">
      <profiles>
        <profile ns="/" node="sensor_link_driver">
          <topics publish="ALLOW">
            <topic>imu/data_raw</topic>
            <topic>imu/mag</topic>
            <topic>wheels/state</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <services reply="ALLOW">
            <service>imu/calibrate_gyro</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the simulated plant (sim_plant: plant), for simulated runs on the lab PC -->
    <enclave path="/testbed/sim_plant">
      <profiles>
        <profile ns="/" node="sim_plant">
          <topics publish="ALLOW">
            <topic>imu/data_raw</topic>
            <topic>imu/mag</topic>
            <topic>wheels/state</topic>
            <topic>imu/data</topic>
            <topic>attitude/ground_truth</topic>
            <topic>/clock</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
            <topic>/diagnostics</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>wheels/voltage_cmd</topic>
            <topic>estop</topic>
          </topics>
          <services reply="ALLOW">
            <service>~/reset_estop</service>
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
    <!-- the operator: ros2 topic pub /estop, ros2 service call, ros2 param, ros2 topic echo -->
    <enclave path="/testbed/operator">
      <profiles>
        <profile ns="/" node="_ros2cli_*">
          <topics publish="ALLOW">
            <topic>estop</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <topics subscribe="ALLOW">
            <topic>imu/data_raw</topic>
            <topic>imu/mag</topic>
            <topic>imu/data</topic>
            <topic>wheels/state</topic>
            <topic>wheels/voltage_cmd</topic>
            <topic>estop</topic>
            <topic>attitude/reference</topic>
            <topic>attitude/ground_truth</topic>
            <topic>controller/sliding_surface</topic>
            <topic>controller/attitude_error</topic>
            <topic>controller/inertia_estimate</topic>
            <topic>controller/disturbance_estimate</topic>
            <topic>controller/voltage</topic>
            <topic>controller/status</topic>
            <topic>/diagnostics</topic>
            <topic>/clock</topic>
            <topic>/rosout</topic>
            <topic>/parameter_events</topic>
          </topics>
          <services request="ALLOW">
            <service>controller/arm</service>
            <service>controller/reset_estimates</service>
            <service>controller/restart_trajectory</service>
            <service>/attitude_controller/reset_estop</service>
            <service>/sim_plant/reset_estop</service>
            <service>/sabertooth_driver/reset_estop</service>
            <service>imu/calibrate_gyro</service>
            <service>/attitude_controller/describe_parameters</service>
            <service>/attitude_controller/get_parameter_types</service>
            <service>/attitude_controller/get_parameters</service>
            <service>/attitude_controller/list_parameters</service>
            <service>/attitude_controller/set_parameters</service>
            <service>/attitude_controller/set_parameters_atomically</service>
            <service>/estimator/describe_parameters</service>
            <service>/estimator/get_parameter_types</service>
            <service>/estimator/get_parameters</service>
            <service>/estimator/list_parameters</service>
            <service>/estimator/set_parameters</service>
            <service>/estimator/set_parameters_atomically</service>
            <service>/sabertooth_driver/describe_parameters</service>
            <service>/sabertooth_driver/get_parameter_types</service>
            <service>/sabertooth_driver/get_parameters</service>
            <service>/sabertooth_driver/list_parameters</service>
            <service>/sabertooth_driver/set_parameters</service>
            <service>/sabertooth_driver/set_parameters_atomically</service>
            <service>/sensor_link_driver/describe_parameters</service>
            <service>/sensor_link_driver/get_parameter_types</service>
            <service>/sensor_link_driver/get_parameters</service>
            <service>/sensor_link_driver/list_parameters</service>
            <service>/sensor_link_driver/set_parameters</service>
            <service>/sensor_link_driver/set_parameters_atomically</service>
            <service>/sim_plant/describe_parameters</service>
            <service>/sim_plant/get_parameter_types</service>
            <service>/sim_plant/get_parameters</service>
            <service>/sim_plant/list_parameters</service>
            <service>/sim_plant/set_parameters</service>
            <service>/sim_plant/set_parameters_atomically</service>
          </services>
          <services reply="ALLOW">
            <service>~/describe_parameters</service>
            <service>~/get_parameter_types</service>
            <service>~/get_parameters</service>
            <service>~/list_parameters</service>
            <service>~/set_parameters</service>
            <service>~/set_parameters_atomically</service>
            <service>~/get_type_description</service>
          </services>
        </profile>
      </profiles>
    </enclave>
  </enclaves>
</policy>
