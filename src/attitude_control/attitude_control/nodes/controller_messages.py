"""Core values <-> ROS messages for the controller: the one place where the topic contract's
field layout is written for attitude_control nodes (docs/interfaces.md). The per-period
messages go out serialized (:class:`Outgoing`); the inputs are read from their CDR by
:mod:`testbed_common.cdr.fields`, the same reader the bag replay uses.
"""
from builtin_interfaces.msg import Time

from testbed_common.cdr import encode as cdr_encode
from testbed_common import quaternion as Q
from testbed_common.nodes import topics


def time_from_s(t_s):
    """builtin_interfaces/Time of a time in seconds (>= 0), rounded to the nanosecond."""
    ns = int(round(t_s * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def stamp_to_s(stamp):
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


class Outgoing:
    """The controller's per-period messages as serialized CDR, ready for ``publish``.

    Each encoder of :mod:`testbed_common.cdr.encode` is built once with the constant fields
    of docs/interfaces.md (frame ids, joint name, array labels); an encode is one ``struct``
    pack, a small fraction of what building and publishing an rclpy object costs
    (bench/bench_cdr.py measures both), in a node whose whole period is short.
    Stamps are integer nanoseconds.
    """

    def __init__(self):
        self._cmd = cdr_encode.Float64MultiArray(
            3, dims=[(','.join(topics.WHEEL_NAMES), 3, 3)])
        self._J = cdr_encode.Float64MultiArray(
            6, dims=[(','.join(topics.INERTIA_LABELS), 6, 6)])
        self._vector = cdr_encode.Vector3Stamped(topics.BODY_FRAME)
        self._ref = cdr_encode.MultiDOFJointTrajectory(topics.LAB_FRAME, ('attitude',))

    def voltage_command(self, e_a):
        """std_msgs/Float64MultiArray of three volts, wheel order x, y, z (layout.dim[0]
        labelled with the wheel names).
        """
        return self._cmd.encode([float(v) for v in e_a])

    def vector3_stamped(self, stamp_ns, v):
        """geometry_msgs/Vector3Stamped in the body frame."""
        return self._vector.encode(stamp_ns, [float(x) for x in v])

    def reference(self, stamp_ns, t_traj, ref):
        """trajectory_msgs/MultiDOFJointTrajectory with one point: q_d (rotation, body in the
        lab), omega_d, omega_dot_d (angular), time_from_start = ``t_traj`` s.
        """
        return self._ref.encode(stamp_ns, Q.to_xyzw(ref.q_d), [float(x) for x in ref.omega_d],
                                [float(x) for x in ref.omega_dot_d],
                                max(0, int(round(t_traj * 1e9))))

    def inertia_estimate(self, J):
        """std_msgs/Float64MultiArray [J11, J12, J13, J22, J23, J33], kg m^2."""
        return self._J.encode([float(J[0][0]), float(J[0][1]), float(J[0][2]), float(J[1][1]),
                               float(J[1][2]), float(J[2][2])])


def reference_fields(msg):
    """(stamp s, q_d, omega_d, omega_dot_d) of an attitude/reference message."""
    p = msg.points[0]
    r = p.transforms[0].rotation
    v, a = p.velocities[0].angular, p.accelerations[0].angular
    return (stamp_to_s(msg.header.stamp), Q.from_xyzw(r.x, r.y, r.z, r.w), (v.x, v.y, v.z),
            (a.x, a.y, a.z))
