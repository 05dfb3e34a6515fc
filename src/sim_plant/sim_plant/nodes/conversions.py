"""Plant core values -> ROS messages: the one place where the plant's messages are built
(field layout of docs/interfaces.md). Floats are copied unchanged, so with noise and
quantisation off the published values are exactly the plant's state."""
import array

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState, MagneticField

from attitude_control import quaternion as Q
from attitude_control.nodes import conversions as ac_conv, topics

NS_PER_S = 1_000_000_000


def parameter_value(value):
    """A ROS parameter value as plain Python (rclpy gives array.array for numeric arrays)."""
    if isinstance(value, (array.array, tuple)):
        return list(value)
    return value


def time_msg(stamp_ns):
    """builtin_interfaces/Time of an integer number of nanoseconds (>= 0)."""
    stamp_ns = int(stamp_ns)
    return Time(sec=stamp_ns // NS_PER_S, nanosec=stamp_ns % NS_PER_S)


def _diag3(var):
    return [float(var[0]), 0.0, 0.0, 0.0, float(var[1]), 0.0, 0.0, 0.0, float(var[2])]


def _vec(target, v):
    target.x, target.y, target.z = float(v[0]), float(v[1]), float(v[2])


def _quat(target, q):
    target.x, target.y, target.z, target.w = Q.to_xyzw(q)


def imu_raw(stamp_ns, sample, gyro_var, accel_var, frame_id=topics.IMU_FRAME):
    """sensor_msgs/Imu of a GY-80 sample: gyro rad/s, specific force m/s^2, no orientation
    (REP-145: orientation_covariance[0] = -1), diagonal covariances."""
    msg = Imu()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    msg.orientation_covariance = [-1.0] + [0.0] * 8
    _vec(msg.angular_velocity, sample.gyro_rad_s)
    msg.angular_velocity_covariance = _diag3(gyro_var)
    _vec(msg.linear_acceleration, sample.accel_m_s2)
    msg.linear_acceleration_covariance = _diag3(accel_var)
    return msg


def magnetic_field(stamp_ns, sample, mag_var, frame_id=topics.IMU_FRAME):
    """sensor_msgs/MagneticField of a GY-80 sample, tesla."""
    msg = MagneticField()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    _vec(msg.magnetic_field, sample.mag_T)
    msg.magnetic_field_covariance = _diag3(mag_var)
    return msg


def joint_state(stamp_ns, position_rad, velocity_rad_s):
    """sensor_msgs/JointState wheel_x, wheel_y, wheel_z: rad and rad/s relative to the body."""
    msg = JointState()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = topics.BODY_FRAME
    msg.name = list(topics.WHEEL_NAMES)
    msg.position = [float(x) for x in position_rad]
    msg.velocity = [float(x) for x in velocity_rad_s]
    return msg


def ground_truth(stamp_ns, q, omega):
    """nav_msgs/Odometry: body in the lab (pose.orientation = to_xyzw(q)), body rate in
    twist.angular (rad/s, body axes = child frame base_link)."""
    msg = Odometry()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = topics.LAB_FRAME
    msg.child_frame_id = topics.BODY_FRAME
    _quat(msg.pose.pose.orientation, q)
    _vec(msg.twist.twist.angular, omega)
    return msg


def imu_data(stamp_ns, data, orientation_var, gyro_var, accel_var,
             frame_id=topics.IMU_FRAME):
    """sensor_msgs/Imu of imu/data: orientation of the body in the lab, rates, acceleration."""
    msg = Imu()
    msg.header.stamp = time_msg(stamp_ns)
    msg.header.frame_id = frame_id
    _quat(msg.orientation, data.q)
    msg.orientation_covariance = _diag3(orientation_var)
    _vec(msg.angular_velocity, data.angular_velocity_rad_s)
    msg.angular_velocity_covariance = _diag3(gyro_var)
    _vec(msg.linear_acceleration, data.linear_acceleration_m_s2)
    msg.linear_acceleration_covariance = _diag3(accel_var)
    return msg


def clock(stamp_ns):
    """rosgraph_msgs/Clock."""
    return Clock(clock=time_msg(stamp_ns))


def diagnostics(name, level, message, hardware_id, values, stamp):
    """diagnostic_msgs/DiagnosticArray with one status (level 0..3, values: dict)."""
    return ac_conv.diagnostic_array(stamp, [ac_conv.status(name, int(level), message, values,
                                                           hardware_id)])
