"""Serialized CDR of the hot-path messages, written by ``struct`` (no rclpy, no message package).

Why by hand: in rclpy, building a message object and publishing it costs many times what
``publisher.publish(some_bytes)`` costs (rclpy 7.1 publishes a ``bytes`` argument as a
serialized message). Each encoder here is built once per publisher with the fields that do not
change (frame ids, names, covariances). It holds one ``struct.Struct`` whose format has the
constant parts as ``s`` fields, already packed, so one encode is one ``pack`` call instead of
building the object and ``serialize_message``-ing it (``bench/bench_cdr.py`` measures both).
``encode`` takes only the per-instant values.

Layout: XCDR1 little endian, as Fast DDS writes it on the wire: the encapsulation header
``00 01 00 00``, then the fields in order, each aligned to its size counted from the end of that
header, padding bytes zero. A string is a uint32 length that counts the NUL, then the UTF-8
bytes and the NUL; a sequence a uint32 count, then the elements (padding before them only when
the count is not zero). Stamps are integer nanoseconds: ``sec = ns // 10**9``,
``nanosec = ns % 10**9``. Floats go out bit-exact (``struct`` ``d``, NaN payloads included).
``struct`` checks the rest: a ``sec`` outside int32, a non-integer stamp or a wrong number of
values raises ``struct.error``; nothing wraps.

What ``rclpy.serialization.serialize_message`` gives differs in two ways, found while writing
the tests (rmw_fastrtps, rclpy 7.1.6): its padding bytes are not zeroed (they hold leftover heap
bytes, e.g. ``idl_`` or pointer fragments), and its buffer has the length of Fast CDR's size
estimate, which pads an empty sequence of doubles as if it had elements, so a message with an
empty double sequence has trailing garbage bytes (JointState, effort empty: 4 bytes with
names, 8 or 12 without; Float64MultiArray of no data: 4). Over DDS it is different: a
JointState or a Float64MultiArray published as an object arrived in a raw subscription with
zero padding and no trailing bytes (checked once here, not in the tests), which is what these
encoders write. Both forms decode to the same fields.

``src/testbed_common/test/test_cdr_encode.py`` checks every encoder against rosbags' serializer
(byte for byte), against ``serialize_message`` of the same message built with the real message
classes (byte for byte outside its padding and trailing bytes), and decodes the bytes with
rclpy, rosbags and :mod:`testbed_common.cdr.fields`.
"""
import struct

NS = 1_000_000_000
_LE_HEADER = b'\x00\x01\x00\x00'


class _Layout:
    """Builds the format of one message: constant runs (padding included) become ``s`` fields,
    per-instant values their ``struct`` codes. ``pos`` counts from the message start.
    """

    def __init__(self):
        self.fmt = ['<']
        self.consts = []
        self._run = bytearray(_LE_HEADER)
        self.pos = 4

    def _align(self, n):
        pad = -(self.pos - 4) % n
        self._run += bytes(pad)
        self.pos += pad

    def const(self, fmt, *values, align):
        """Constant values (``struct`` codes ``fmt``), aligned to ``align``."""
        self._align(align)
        b = struct.pack('<' + fmt, *values)
        self._run += b
        self.pos += len(b)

    def string(self, text):
        b = text.encode('utf-8')
        if b'\x00' in b:
            raise ValueError(f'string {text!r} holds a NUL')
        self.const(f'I{len(b) + 1}s', len(b) + 1, b + b'\x00', align=4)

    def strings(self, texts):
        self.const('I', len(texts), align=4)
        for t in texts:
            self.string(t)

    def doubles(self, values):
        """A constant fixed array of doubles."""
        if values:
            self.const(f'{len(values)}d', *values, align=8)

    def double_seq(self, values):
        """A constant sequence<double>."""
        self.const('I', len(values), align=4)
        self.doubles(values)

    def value(self, code, count, size):
        """``count`` per-instant values of ``struct`` code ``code`` and ``size`` bytes."""
        if count == 0:
            return
        self._align(size)
        self._flush()
        self.fmt.append(f'{count}{code}')
        self.pos += count * size

    def stamp(self):
        """Per-instant builtin_interfaces/Time or Duration: sec int32, nanosec uint32."""
        self._align(4)
        self._flush()
        self.fmt.append('iI')
        self.pos += 8

    def _flush(self):
        if self._run:
            self.fmt.append(f'{len(self._run)}s')
            self.consts.append(bytes(self._run))
            self._run = bytearray()

    def build(self):
        """(struct.Struct, constant runs in order); the message may end with a constant run."""
        self._flush()
        st = struct.Struct(''.join(self.fmt))
        assert st.size == self.pos
        return st, self.consts


def _check(name, values, n):
    values = [float(v) for v in values]
    if len(values) != n:
        raise ValueError(f'{name} needs {n} values, got {len(values)}')
    return values


def _header(lay, frame_id):
    lay.stamp()
    lay.string(frame_id)


class Float64MultiArray:
    """std_msgs/Float64MultiArray of ``n`` doubles. ``dims`` is the constant layout.dim, a list
    of (label, size, stride), empty by default; layout.data_offset is 0.
    """

    def __init__(self, n, dims=()):
        lay = _Layout()
        lay.const('I', len(dims), align=4)
        for label, size, stride in dims:
            lay.string(label)
            lay.const('II', size, stride, align=4)
        lay.const('II', 0, n, align=4)          # data_offset, len(data)
        lay.value('d', n, 8)
        st, c = lay.build()
        self.n = n
        self._pack = st.pack
        self._c0 = c[0]

    def encode(self, data):
        return self._pack(self._c0, *data)


class Imu:
    """sensor_msgs/Imu; constant frame_id and the three covariances (9 doubles each, zeros by
    default). ``encode(ns, orientation xyzw, angular_velocity, linear_acceleration)``.
    """

    def __init__(self, frame_id, orientation_covariance=(0.0,) * 9,
                 angular_velocity_covariance=(0.0,) * 9,
                 linear_acceleration_covariance=(0.0,) * 9):
        lay = _Layout()
        _header(lay, frame_id)
        lay.value('d', 4, 8)
        lay.doubles(_check('orientation_covariance', orientation_covariance, 9))
        lay.value('d', 3, 8)
        lay.doubles(_check('angular_velocity_covariance', angular_velocity_covariance, 9))
        lay.value('d', 3, 8)
        lay.doubles(_check('linear_acceleration_covariance', linear_acceleration_covariance, 9))
        st, (self._c0, self._c1, self._c2, self._c3, self._c4) = lay.build()
        self._pack = st.pack

    def encode(self, ns, q, w, a):
        return self._pack(self._c0, ns // NS, ns % NS, self._c1, *q, self._c2, *w, self._c3,
                          *a, self._c4)


class MagneticField:
    """sensor_msgs/MagneticField; constant frame_id and covariance. ``encode(ns, field xyz)``."""

    def __init__(self, frame_id, covariance=(0.0,) * 9):
        lay = _Layout()
        _header(lay, frame_id)
        lay.value('d', 3, 8)
        lay.doubles(_check('magnetic_field_covariance', covariance, 9))
        st, (self._c0, self._c1, self._c2) = lay.build()
        self._pack = st.pack

    def encode(self, ns, b):
        return self._pack(self._c0, ns // NS, ns % NS, self._c1, *b, self._c2)


class JointState:
    """sensor_msgs/JointState; constant frame_id and names, effort empty.
    ``encode(ns, positions, velocities)``, as many of each as names.
    """

    def __init__(self, frame_id, names):
        n = len(names)
        lay = _Layout()
        _header(lay, frame_id)
        lay.strings(list(names))
        lay.const('I', n, align=4)
        lay.value('d', n, 8)
        lay.const('I', n, align=4)
        lay.value('d', n, 8)
        lay.const('I', 0, align=4)              # effort
        st, c = lay.build()
        self.n = n
        self._pack = st.pack
        if n:
            self._c0, self._c1, self._c2, self._c3 = c
        else:                                   # no values: the counts are one constant run
            self._c0, self._c1 = c

    def encode(self, ns, position, velocity):
        if self.n:
            return self._pack(self._c0, ns // NS, ns % NS, self._c1, *position, self._c2,
                              *velocity, self._c3)
        if len(position) or len(velocity):
            raise struct.error('JointState without names takes no positions or velocities')
        return self._pack(self._c0, ns // NS, ns % NS, self._c1)


class Odometry:
    """nav_msgs/Odometry; constant frame_id, child_frame_id and the two covariances (36 doubles
    each, zeros by default); position and linear twist zero.
    ``encode(ns, orientation xyzw, angular velocity xyz)``.
    """

    def __init__(self, frame_id, child_frame_id, pose_covariance=(0.0,) * 36,
                 twist_covariance=(0.0,) * 36):
        lay = _Layout()
        _header(lay, frame_id)
        lay.string(child_frame_id)
        lay.doubles([0.0] * 3)                  # pose.pose.position
        lay.value('d', 4, 8)                    # pose.pose.orientation
        lay.doubles(_check('pose_covariance', pose_covariance, 36) + [0.0] * 3)  # + linear
        lay.value('d', 3, 8)                    # twist.twist.angular
        lay.doubles(_check('twist_covariance', twist_covariance, 36))
        st, (self._c0, self._c1, self._c2, self._c3) = lay.build()
        self._pack = st.pack

    def encode(self, ns, q, w):
        return self._pack(self._c0, ns // NS, ns % NS, self._c1, *q, self._c2, *w, self._c3)


class Clock:
    """rosgraph_msgs/Clock. ``encode(ns)``."""

    def __init__(self):
        lay = _Layout()
        lay.stamp()
        st, (self._c0,) = lay.build()
        self._pack = st.pack

    def encode(self, ns):
        return self._pack(self._c0, ns // NS, ns % NS)


class Vector3Stamped:
    """geometry_msgs/Vector3Stamped; constant frame_id. ``encode(ns, xyz)``."""

    def __init__(self, frame_id):
        lay = _Layout()
        _header(lay, frame_id)
        lay.value('d', 3, 8)
        st, (self._c0, self._c1) = lay.build()
        self._pack = st.pack

    def encode(self, ns, v):
        return self._pack(self._c0, ns // NS, ns % NS, self._c1, *v)


class MultiDOFJointTrajectory:
    """trajectory_msgs/MultiDOFJointTrajectory with constant frame_id and joint_names and one
    point: one transform (translation zero), one velocity and one acceleration twist (linear
    zero). ``encode(ns, rotation xyzw, omega xyz, omega_dot xyz, time_from_start ns)``.
    """

    def __init__(self, frame_id, joint_names=('attitude',)):
        lay = _Layout()
        _header(lay, frame_id)
        lay.strings(list(joint_names))
        lay.const('II', 1, 1, align=4)          # len(points), len(points[0].transforms)
        lay.doubles([0.0] * 3)                  # translation
        lay.value('d', 4, 8)                    # rotation
        lay.const('I', 1, align=4)              # len(velocities)
        lay.doubles([0.0] * 3)                  # linear
        lay.value('d', 3, 8)                    # angular
        lay.const('I', 1, align=4)              # len(accelerations)
        lay.doubles([0.0] * 3)
        lay.value('d', 3, 8)
        lay.stamp()                             # time_from_start
        st, (self._c0, self._c1, self._c2, self._c3) = lay.build()
        self._pack = st.pack

    def encode(self, ns, q, w, w_dot, t_ns):
        return self._pack(self._c0, ns // NS, ns % NS, self._c1, *q, self._c2, *w, self._c3,
                          *w_dot, t_ns // NS, t_ns % NS)
