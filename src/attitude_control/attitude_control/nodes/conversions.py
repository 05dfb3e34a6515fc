"""Core values <-> ROS messages for the controller: the one place where the topic contract's
field layout is written for attitude_control nodes (docs/interfaces.md)."""
from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Transform, Twist, Vector3Stamped
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from attitude_control import quaternion as Q
from . import topics

OK, WARN, ERROR, STALE = b'\x00', b'\x01', b'\x02', b'\x03'


def time_from_s(t_s):
    """builtin_interfaces/Time of a time in seconds (>= 0), rounded to the nanosecond."""
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_s(stamp):
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def imu_fields(msg):
    """(stamp s, frame_id, orientation xyzw, angular velocity) of a sensor_msgs/Imu."""
    o, w = msg.orientation, msg.angular_velocity
    return (stamp_to_s(msg.header.stamp), msg.header.frame_id, (o.x, o.y, o.z, o.w),
            (w.x, w.y, w.z))


def wheel_fields(msg):
    """(stamp s, names, velocities) of a sensor_msgs/JointState."""
    return stamp_to_s(msg.header.stamp), list(msg.name), list(msg.velocity)


def voltage_command(e_a):
    """std_msgs/Float64MultiArray of three volts, wheel order x, y, z."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(topics.WHEEL_NAMES), size=3,
                                          stride=3)]
    msg.data = [float(v) for v in e_a]
    return msg


def vector3_stamped(stamp, frame_id, v):
    """geometry_msgs/Vector3Stamped."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.vector.x, msg.vector.y, msg.vector.z = (float(x) for x in v)
    return msg


def inertia_estimate(J):
    """std_msgs/Float64MultiArray [J11, J12, J13, J22, J23, J33], kg m^2."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=','.join(topics.INERTIA_LABELS), size=6,
                                          stride=6)]
    msg.data = [float(J[0][0]), float(J[0][1]), float(J[0][2]), float(J[1][1]),
                float(J[1][2]), float(J[2][2])]
    return msg


def reference(stamp, t_traj, ref):
    """trajectory_msgs/MultiDOFJointTrajectory with one point: q_d, omega_d, omega_dot_d."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = topics.LAB_FRAME
    msg.joint_names = ['attitude']
    tf = Transform()
    tf.rotation.x, tf.rotation.y, tf.rotation.z, tf.rotation.w = Q.to_xyzw(ref.q_d)
    vel, acc = Twist(), Twist()
    vel.angular.x, vel.angular.y, vel.angular.z = (float(x) for x in ref.omega_d)
    acc.angular.x, acc.angular.y, acc.angular.z = (float(x) for x in ref.omega_dot_d)
    ns = max(0, int(round(t_traj * 1e9)))
    point = MultiDOFJointTrajectoryPoint(
        transforms=[tf], velocities=[vel], accelerations=[acc],
        time_from_start=Duration(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000))
    msg.points = [point]
    return msg


def reference_fields(msg):
    """(stamp s, q_d, omega_d, omega_dot_d) of an attitude/reference message."""
    p = msg.points[0]
    r = p.transforms[0].rotation
    v, a = p.velocities[0].angular, p.accelerations[0].angular
    return (stamp_to_s(msg.header.stamp), Q.from_xyzw(r.x, r.y, r.z, r.w), (v.x, v.y, v.z),
            (a.x, a.y, a.z))


def diagnostic_value(value):
    """A /diagnostics value as text: true/false, floats to 9 significant digits, else str."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, float):
        return f'{value:.9g}'
    return str(value)


def status(name, level, message, values, hardware_id=''):
    """diagnostic_msgs/DiagnosticStatus (level OK/WARN/ERROR/STALE or 0..3) of a dict."""
    if isinstance(level, int):
        level = bytes([level])
    return DiagnosticStatus(level=level, name=name, message=str(message),
                            hardware_id=hardware_id,
                            values=[KeyValue(key=str(k), value=diagnostic_value(v))
                                    for k, v in values.items()])


def diagnostic_array(stamp, statuses):
    """diagnostic_msgs/DiagnosticArray."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
