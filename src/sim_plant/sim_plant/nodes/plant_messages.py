"""Plant core values -> ROS messages: the one place where the plant's messages are built
(field layout of docs/interfaces.md), serialized (:class:`Outgoing`). Floats are copied
unchanged, so with noise and quantisation off the published values are exactly the plant's
state.
"""
import array

from builtin_interfaces.msg import Time

from testbed_common.cdr import encode as cdr_encode
from testbed_common import quaternion as Q
from testbed_common.nodes import diagnostics as diag, topics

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


def _f3(v):
    return (float(v[0]), float(v[1]), float(v[2]))


_TRUTH = cdr_encode.Odometry(topics.LAB_FRAME, topics.BODY_FRAME)


def ground_truth(stamp_ns, q, omega):
    """nav_msgs/Odometry, serialized: body in the lab (pose.orientation = to_xyzw(q)), body
    rate in twist.angular (rad/s, body axes = child frame base_link); the rest zero.
    """
    return _TRUTH.encode(int(stamp_ns), Q.to_xyzw(q), _f3(omega))


class Outgoing:
    """The plant's per-instant messages as serialized CDR, ready for ``publish``.

    Each encoder of :mod:`testbed_common.cdr.encode` is built once with the constant fields
    (frame ids, joint names, the run's covariances); an encode is one ``struct`` pack, where
    building and publishing rclpy objects would be a large share of each lockstep period
    (bench/bench_cdr.py measures both). Stamps are integer nanoseconds.
    """

    def __init__(self, orientation_var, imu_data_gyro_var, gyro_var, accel_var, mag_var,
                 frame_id=topics.IMU_FRAME):
        """The covariance diagonals of the run: imu/data (orientation, rate, acceleration),
        imu/data_raw (rate, acceleration) and imu/mag.
        """
        self._wheels = cdr_encode.JointState(topics.BODY_FRAME, topics.WHEEL_NAMES)
        self._imu_data = cdr_encode.Imu(frame_id, _diag3(orientation_var),
                                        _diag3(imu_data_gyro_var), _diag3(accel_var))
        # REP-145: no orientation in imu/data_raw, orientation_covariance[0] = -1
        self._imu_raw = cdr_encode.Imu(frame_id, [-1.0] + [0.0] * 8, _diag3(gyro_var),
                                       _diag3(accel_var))
        self._mag = cdr_encode.MagneticField(frame_id, _diag3(mag_var))
        self._clock = cdr_encode.Clock()

    def joint_state(self, stamp_ns, position_rad, velocity_rad_s):
        """sensor_msgs/JointState wheel_x, wheel_y, wheel_z: rad and rad/s relative to the
        body, frame base_link.
        """
        return self._wheels.encode(int(stamp_ns), _f3(position_rad), _f3(velocity_rad_s))

    def imu_data(self, stamp_ns, data):
        """sensor_msgs/Imu of imu/data: orientation of the body in the lab, rates,
        acceleration.
        """
        return self._imu_data.encode(int(stamp_ns), Q.to_xyzw(data.q),
                                     _f3(data.angular_velocity_rad_s),
                                     _f3(data.linear_acceleration_m_s2))

    def imu_raw(self, stamp_ns, sample):
        """sensor_msgs/Imu of a GY-80 sample: gyro rad/s, specific force m/s^2; orientation
        unknown (the message default, identity, with orientation_covariance[0] = -1).
        """
        return self._imu_raw.encode(int(stamp_ns), (0.0, 0.0, 0.0, 1.0), _f3(sample.gyro_rad_s),
                                    _f3(sample.accel_m_s2))

    def magnetic_field(self, stamp_ns, sample):
        """sensor_msgs/MagneticField of a GY-80 sample, tesla."""
        return self._mag.encode(int(stamp_ns), _f3(sample.mag_T))

    def ground_truth(self, stamp_ns, q, omega):
        """:func:`ground_truth`."""
        return ground_truth(stamp_ns, q, omega)

    def clock(self, stamp_ns):
        """rosgraph_msgs/Clock."""
        return self._clock.encode(int(stamp_ns))


def diagnostics(name, level, message, hardware_id, values, stamp):
    """diagnostic_msgs/DiagnosticArray with one status (level 0..3, values: dict)."""
    return diag.array([diag.status(name, int(level), message, hardware_id, values)], stamp=stamp)
