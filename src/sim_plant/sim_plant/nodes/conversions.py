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


# Each message: a ``_fill_*`` function writes what changes every instant, the builder of the
# same name sets the constant fields once and fills the rest; ReusedMessages refills its own.

def _fill_imu_raw(msg, stamp_ns, sample):
    _set_stamp(msg.header.stamp, stamp_ns)
    _vec(msg.angular_velocity, sample.gyro_rad_s)
    _vec(msg.linear_acceleration, sample.accel_m_s2)
    return msg


def imu_raw(stamp_ns, sample, gyro_var, accel_var, frame_id=topics.IMU_FRAME):
    """sensor_msgs/Imu of a GY-80 sample: gyro rad/s, specific force m/s^2, no orientation
    (REP-145: orientation_covariance[0] = -1), diagonal covariances."""
    msg = Imu()
    msg.header.frame_id = frame_id
    msg.orientation_covariance = [-1.0] + [0.0] * 8
    msg.angular_velocity_covariance = _diag3(gyro_var)
    msg.linear_acceleration_covariance = _diag3(accel_var)
    return _fill_imu_raw(msg, stamp_ns, sample)


def _fill_magnetic_field(msg, stamp_ns, sample):
    _set_stamp(msg.header.stamp, stamp_ns)
    _vec(msg.magnetic_field, sample.mag_T)
    return msg


def magnetic_field(stamp_ns, sample, mag_var, frame_id=topics.IMU_FRAME):
    """sensor_msgs/MagneticField of a GY-80 sample, tesla."""
    msg = MagneticField()
    msg.header.frame_id = frame_id
    msg.magnetic_field_covariance = _diag3(mag_var)
    return _fill_magnetic_field(msg, stamp_ns, sample)


def _fill_joint_state(msg, stamp_ns, position_rad, velocity_rad_s):
    _set_stamp(msg.header.stamp, stamp_ns)
    msg.position = array.array('d', [float(x) for x in position_rad])
    msg.velocity = array.array('d', [float(x) for x in velocity_rad_s])
    return msg


def joint_state(stamp_ns, position_rad, velocity_rad_s):
    """sensor_msgs/JointState wheel_x, wheel_y, wheel_z: rad and rad/s relative to the body."""
    msg = JointState()
    msg.header.frame_id = topics.BODY_FRAME
    msg.name = list(topics.WHEEL_NAMES)
    return _fill_joint_state(msg, stamp_ns, position_rad, velocity_rad_s)


def _fill_ground_truth(msg, stamp_ns, q, omega):
    _set_stamp(msg.header.stamp, stamp_ns)
    _quat(msg.pose.pose.orientation, q)
    _vec(msg.twist.twist.angular, omega)
    return msg


def ground_truth(stamp_ns, q, omega):
    """nav_msgs/Odometry: body in the lab (pose.orientation = to_xyzw(q)), body rate in
    twist.angular (rad/s, body axes = child frame base_link)."""
    msg = Odometry()
    msg.header.frame_id = topics.LAB_FRAME
    msg.child_frame_id = topics.BODY_FRAME
    return _fill_ground_truth(msg, stamp_ns, q, omega)


def _fill_imu_data(msg, stamp_ns, data):
    _set_stamp(msg.header.stamp, stamp_ns)
    _quat(msg.orientation, data.q)
    _vec(msg.angular_velocity, data.angular_velocity_rad_s)
    _vec(msg.linear_acceleration, data.linear_acceleration_m_s2)
    return msg


def imu_data(stamp_ns, data, orientation_var, gyro_var, accel_var,
             frame_id=topics.IMU_FRAME):
    """sensor_msgs/Imu of imu/data: orientation of the body in the lab, rates, acceleration."""
    msg = Imu()
    msg.header.frame_id = frame_id
    msg.orientation_covariance = _diag3(orientation_var)
    msg.angular_velocity_covariance = _diag3(gyro_var)
    msg.linear_acceleration_covariance = _diag3(accel_var)
    return _fill_imu_data(msg, stamp_ns, data)


def clock(stamp_ns):
    """rosgraph_msgs/Clock."""
    return Clock(clock=time_msg(stamp_ns))


def _set_stamp(stamp, stamp_ns):
    stamp_ns = int(stamp_ns)
    stamp.sec, stamp.nanosec = stamp_ns // NS_PER_S, stamp_ns % NS_PER_S


class ReusedMessages:
    """The plant's per-instant messages as one object per topic, refilled in place.

    Building a message costs 2-13 us in rclpy (nested messages, covariance arrays), about a
    third of the plant node's work per lockstep period; publishing copies the message into the
    middleware at once, so one object per topic can be refilled and published again (as the
    controller node does with its command). Each method returns that object with the content
    of the builder of the same name (both use the same ``_fill_*``); the constant fields (frame
    ids, joint names, covariances) are set once here. Hold on to a returned message only until
    the next call of the same method.
    """

    def __init__(self, orientation_var, imu_data_gyro_var, gyro_var, accel_var, mag_var,
                 frame_id=topics.IMU_FRAME):
        """The covariance diagonals of the run: imu/data (orientation, rate, acceleration),
        imu/data_raw (rate, acceleration) and imu/mag."""
        self._wheels = joint_state(0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._imu_data = imu_data(0, _ZeroImu, orientation_var, imu_data_gyro_var, accel_var,
                                  frame_id)
        self._imu_raw = imu_raw(0, _ZeroImu, gyro_var, accel_var, frame_id)
        self._mag = magnetic_field(0, _ZeroImu, mag_var, frame_id)
        self._truth = ground_truth(0, (1.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
        self._clock = clock(0)

    def joint_state(self, stamp_ns, position_rad, velocity_rad_s):
        """:func:`joint_state`, refilled."""
        return _fill_joint_state(self._wheels, stamp_ns, position_rad, velocity_rad_s)

    def imu_data(self, stamp_ns, data):
        """:func:`imu_data` with the covariances of the constructor, refilled."""
        return _fill_imu_data(self._imu_data, stamp_ns, data)

    def imu_raw(self, stamp_ns, sample):
        """:func:`imu_raw` with the covariances of the constructor, refilled."""
        return _fill_imu_raw(self._imu_raw, stamp_ns, sample)

    def magnetic_field(self, stamp_ns, sample):
        """:func:`magnetic_field` with the covariance of the constructor, refilled."""
        return _fill_magnetic_field(self._mag, stamp_ns, sample)

    def ground_truth(self, stamp_ns, q, omega):
        """:func:`ground_truth`, refilled."""
        return _fill_ground_truth(self._truth, stamp_ns, q, omega)

    def clock(self, stamp_ns):
        """:func:`clock`, refilled."""
        _set_stamp(self._clock.clock, stamp_ns)
        return self._clock


class _ZeroImu:
    """Placeholder contents for the first fill of :class:`ReusedMessages`."""

    q = (1.0, 0.0, 0.0, 0.0)
    angular_velocity_rad_s = linear_acceleration_m_s2 = gyro_rad_s = accel_m_s2 = mag_T = (
        0.0, 0.0, 0.0)


def diagnostics(name, level, message, hardware_id, values, stamp):
    """diagnostic_msgs/DiagnosticArray with one status (level 0..3, values: dict)."""
    return ac_conv.diagnostic_array(stamp, [ac_conv.status(name, int(level), message, values,
                                                           hardware_id)])
