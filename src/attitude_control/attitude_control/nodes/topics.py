"""The topic contract in code: names (relative, so a namespace can hold a second testbed), QoS
profiles and units. docs/interfaces.md is the prose version; both nodes and tests import these.
"""
import time

from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, qos_profile_sensor_data, QoSProfile,
                       ReliabilityPolicy)

IMU_RAW = 'imu/data_raw'              # sensor_msgs/Imu: rad/s, m/s^2 specific force, imu_link
IMU_MAG = 'imu/mag'                   # sensor_msgs/MagneticField: tesla
IMU_DATA = 'imu/data'                 # sensor_msgs/Imu: orientation body in lab + rates
WHEELS_STATE = 'wheels/state'         # sensor_msgs/JointState: wheel_x/y/z, rad, rad/s
VOLTAGE_CMD = 'wheels/voltage_cmd'    # std_msgs/Float64MultiArray: [V_x, V_y, V_z] volts
ESTOP = 'estop'                       # std_msgs/Bool: true latches; reset ~/reset_estop
REFERENCE = 'attitude/reference'      # trajectory_msgs/MultiDOFJointTrajectory (q_d, w_d, w_dot_d)
GROUND_TRUTH = 'attitude/ground_truth'  # nav_msgs/Odometry (simulated plant only)
SLIDING = 'controller/sliding_surface'          # geometry_msgs/Vector3Stamped, rad/s
ATTITUDE_ERROR = 'controller/attitude_error'    # geometry_msgs/Vector3Stamped, rad (roll,
#                                                 pitch, yaw Euler errors, 3-2-1)
INERTIA_ESTIMATE = 'controller/inertia_estimate'  # std_msgs/Float64MultiArray, kg m^2
DISTURBANCE_ESTIMATE = 'controller/disturbance_estimate'  # geometry_msgs/Vector3Stamped, N m
VOLTAGE_TELEMETRY = 'controller/voltage'         # geometry_msgs/Vector3Stamped, V (stamped
#                                                 copy of wheels/voltage_cmd)
CONTROLLER_STATUS = 'controller/status'         # diagnostic_msgs/DiagnosticStatus
DIAGNOSTICS = '/diagnostics'                    # diagnostic_msgs/DiagnosticArray

ARM_SERVICE = 'controller/arm'                   # std_srvs/SetBool
RESET_ESTIMATES_SERVICE = 'controller/reset_estimates'    # std_srvs/Trigger
RESTART_TRAJECTORY_SERVICE = 'controller/restart_trajectory'  # std_srvs/Trigger

WHEEL_NAMES = ('wheel_x', 'wheel_y', 'wheel_z')
IMU_FRAME = 'imu_link'
BODY_FRAME = 'base_link'
LAB_FRAME = 'lab'
INERTIA_LABELS = ('J11', 'J12', 'J13', 'J22', 'J23', 'J33')

#: Sensor topics: best effort, keep last 5 (subscribe best effort too).
SENSOR_QOS = qos_profile_sensor_data
#: Wheel voltage commands: reliable, keep last 10.
COMMAND_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: E-stop, written and read: reliable and transient-local, so a late subscriber still sees a
#: latched true from a transient-local writer.
ESTOP_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_LAST,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: E-stop, read a second time: reliable and volatile, so a volatile writer (``ros2 topic pub``
#: with its default QoS) reaches every node too (a transient-local reader never matches it).
ESTOP_VOLATILE_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                                reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
#: Telemetry and reference: reliable, keep last 10.
TELEMETRY_QOS = QoSProfile(depth=10, history=HistoryPolicy.KEEP_LAST,
                           reliability=ReliabilityPolicy.RELIABLE,
                           durability=DurabilityPolicy.VOLATILE)
#: Lockstep runs: every per-period topic reliable and keep-all, written and read. A reader that
#: falls behind fills the writer's history (Fast DDS holds 5000 samples) and then holds the
#: writer back (:func:`publish_held`) instead of losing a period: back-pressure, not loss.
LOCKSTEP_QOS = QoSProfile(depth=1, history=HistoryPolicy.KEEP_ALL,
                          reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)


class BackPressureTimeout(RuntimeError):
    """A keep-all writer could not hand a sample over for longer than its give-up time."""


def publish_now(pub, msg):
    """Publish ``msg`` as it is (a keep-last writer never refuses): :func:`publish_held`'s
    counterpart for the nodes' ``_send`` outside lockstep."""
    pub.publish(msg)


def publish_held(pub, msg, give_up_s=60.0):
    """Publish ``msg`` on a :data:`LOCKSTEP_QOS` publisher, waiting while a reader is behind.

    Fast DDS refuses a keep-all write once the writer's history is full of samples a reliable
    reader has not acknowledged: it blocks for its max_blocking_time (100 ms), then fails, and
    rclpy raises RCLError 'cannot publish data'. That is a slow reader, not an error: try
    again until it catches up. After ``give_up_s`` of refusals raise
    :class:`BackPressureTimeout` naming the topic (a reader that is stuck, not slow). Any
    other error (e.g. a context already shut down) is raised at once.
    """
    deadline = None                     # set at the first refusal (the hot path: none)
    while True:
        try:
            pub.publish(msg)
            return
        except _rclpy.RCLError as exc:
            if _HISTORY_FULL not in str(exc):
                raise
            now = time.monotonic()
            deadline = deadline or now + give_up_s
            if now > deadline:
                raise BackPressureTimeout(
                    f'{pub.topic_name}: its {pub.get_subscription_count()} reader(s) took no '
                    f'sample for {give_up_s:g} s (keep-all history full)') from None
        time.sleep(0.001)


_HISTORY_FULL = 'cannot publish data'     # rmw_fastrtps' message for a refused write
