"""The fields the suite needs, read straight from serialized CDR (no rclpy, no message package).

Why by hand: building message objects costs far more than reading a few fields. rclpy's
``take_message`` into Python objects costs several times what taking the raw bytes costs, the
more so for the larger messages (Odometry, MultiDOFJointTrajectory), and rosbags' generic
deserializer is not cheaper; one ``struct`` format reads the needed fields in a fraction of
rclpy's ``deserialize_message`` (``bench/bench_cdr.py`` measures each). The
nodes take their hot-path topics raw and the replay harness reads bags with these functions.

Layout: XCDR1, what ROS 2 Jazzy's Fast DDS writes and rosbag2 stores. A 4-byte encapsulation
header (0x00 0x01 for little endian, 0x00 0x00 for big endian), then the fields in order, each
aligned to its size counted from the end of that header. A string is a uint32 length that counts
the terminating NUL, then the bytes. A sequence is a uint32 count, then the elements; the
padding before the elements is there only when the count is not zero. Fixed arrays have no
count. Every function reads only the bytes up to its last field and raises :class:`CdrError`,
naming the byte offset (from the first byte of the message) and the field, when they are missing
or malformed (a string without its NUL or not UTF-8 included). Stamps are
``sec + nanosec * 1e-9``, the expression of
``attitude_control.nodes.controller_messages.stamp_to_s``, so both give the same float.

``src/testbed_common/test/test_cdr_fields.py`` checks every reader against rosbags'
deserializer, in both byte orders, and on truncated and malformed bytes;
``src/testbed_common/test/test_cdr_encode.py`` reads back the bytes of
:mod:`testbed_common.cdr.encode`.
"""
import struct


class CdrError(ValueError):
    """The bytes are not a message of the expected layout."""


def _endian(raw):
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        raise CdrError(f'not a CDR message (header {bytes(raw[:4]).hex()})')
    return '<' if raw[1] == 1 else '>'


def _pad(pos, n):
    """Padding before a field of size ``n`` at byte ``pos`` (counted from the message start,
    alignment from the end of the 4-byte header).
    """
    return -(pos - 4) % n


def _need(raw, end, what, i=None):
    """CdrError unless ``raw`` has ``end`` bytes; ``what`` is the field (``what[i]``)."""
    if end > len(raw):
        raise CdrError(f'message ends at byte {len(raw)}, needs {end} ({_name(what, i)})')


def _name(what, i):
    return what if i is None else f'{what}[{i}]'


_U32 = {'<': struct.Struct('<I'), '>': struct.Struct('>I')}
_STAMP = {'<': struct.Struct('<iII'), '>': struct.Struct('>iII')}   # sec, nanosec, len(frame)


def _text(raw, start, end, what, i=None):
    """The UTF-8 text of a string's bytes ``raw[start:end]``, ``end`` being its NUL."""
    if raw[end] != 0:
        raise CdrError(f'string at byte {start - 4} ({_name(what, i)}) does not end with NUL')
    try:
        return bytes(raw[start:end]).decode('utf-8')
    except UnicodeDecodeError as exc:
        raise CdrError(f'string at byte {start - 4} ({_name(what, i)}) is not UTF-8 ({exc})'
                       ) from None


def _header(raw, e):
    """(stamp s, frame_id, position after the header) of a message starting with a Header."""
    if len(raw) < 16:
        _need(raw, 16, 'header')
    sec, nanosec, n = _STAMP[e].unpack_from(raw, 4)
    end = 16 + n
    if n == 0 or end > len(raw):
        raise CdrError(f'bad string length {n} at byte 12 (header.frame_id), message ends at '
                       f'byte {len(raw)}')
    try:
        if not raw[end - 1]:
            return sec + nanosec * 1e-9, bytes(raw[16:end - 1]).decode('utf-8'), end
    except UnicodeDecodeError:
        pass
    _text(raw, 16, end - 1, 'header.frame_id')      # raises, naming the problem


def _count_at(raw, e, pos, what, i=None):
    """(uint32, position after) of a sequence count or string length at ``pos`` (aligned)."""
    pos += -pos % 4                       # the header is 4 bytes: same alignment
    _need(raw, pos + 4, what, i)
    return _U32[e].unpack_from(raw, pos)[0], pos + 4


def _string_at(raw, e, pos, what, i=None):
    """(text, position after) of a string at ``pos``."""
    n, start = _count_at(raw, e, pos, what, i)
    end = start + n
    if n == 0 or end > len(raw):
        raise CdrError(f'bad string length {n} at byte {start - 4} ({_name(what, i)}), message '
                       f'ends at byte {len(raw)}')
    return _text(raw, start, end - 1, what, i), end


def _strings_at(raw, e, pos, what):
    """(list of text, position after) of a sequence<string> at ``pos``."""
    n, pos = _count_at(raw, e, pos, what)
    out = []
    for i in range(n):
        s, pos = _string_at(raw, e, pos, what, i)
        out.append(s)
    return out, pos


def _doubles_at(raw, e, pos, what):
    """(list of float64, position after) of a sequence<double> whose count is at ``pos``."""
    n, pos = _count_at(raw, e, pos, what)
    if n:
        pos += _pad(pos, 8)
    end = pos + 8 * n
    _need(raw, end, what)
    return list(struct.unpack_from(f'{e}{n}d', raw, pos)), end


def _doubles(raw, e, pos, st, what):
    """The values of the fixed-size struct ``st`` at ``pos`` aligned to 8."""
    pos += _pad(pos, 8)
    _need(raw, pos + st.size, what)
    return st.unpack_from(raw, pos)


_IMU = {e: struct.Struct(e + '4d72x3d') for e in '<>'}   # orientation, covariance, rates


def imu_fields(raw):
    """(stamp s, frame_id, orientation xyzw, angular velocity) of a sensor_msgs/Imu."""
    e = _endian(raw)
    stamp, frame, pos = _header(raw, e)
    v = _doubles(raw, e, pos, _IMU[e], 'orientation .. angular_velocity')
    return stamp, frame, v[:4], v[4:]


def joint_state_all(raw):
    """(stamp s, names, positions, velocities) of a sensor_msgs/JointState (lists).
    Written out in one piece: it is on the controller's hot path.
    """
    e = _endian(raw)
    stamp, _, pos = _header(raw, e)
    u32 = _U32[e].unpack_from
    size = len(raw)
    pos += -pos % 4                       # the header is 4 bytes: same alignment
    if pos + 4 > size:
        _need(raw, pos + 4, 'name')
    (n,) = u32(raw, pos)
    pos += 4
    names = []
    for i in range(n):
        pos += -pos % 4
        if pos + 4 > size:
            _need(raw, pos + 4, 'name', i)
        (k,) = u32(raw, pos)
        end = pos + 4 + k
        if k == 0 or end > size or raw[end - 1]:
            _string_at(raw, e, pos, 'name', i)        # raises, naming the problem
        try:
            names.append(bytes(raw[pos + 4:end - 1]).decode('utf-8'))
        except UnicodeDecodeError:
            _text(raw, pos + 4, end - 1, 'name', i)
        pos = end
    out = [stamp, names]
    for what in ('position', 'velocity'):
        pos += -pos % 4
        if pos + 4 > size:
            _need(raw, pos + 4, what)
        (m,) = u32(raw, pos)
        pos += 4
        if m:
            pos += -(pos - 4) % 8
        end = pos + 8 * m
        if end > size:
            _need(raw, end, what)
        out.append(list(struct.unpack_from(f'{e}{m}d', raw, pos)))
        pos = end
    return tuple(out)


def joint_state_fields(raw):
    """(stamp s, names, velocities) of a sensor_msgs/JointState."""
    stamp, names, _, velocity = joint_state_all(raw)
    return stamp, names, velocity


def float64_array_data(raw):
    """data of a std_msgs/Float64MultiArray."""
    e = _endian(raw)
    n, pos = _count_at(raw, e, 4, 'layout.dim')
    for i in range(n):                    # layout.dim: label, size, stride
        _, pos = _string_at(raw, e, pos, 'layout.dim', i)
        pos += -pos % 4 + 8
        _need(raw, pos, 'layout.dim (size, stride)', i)
    _, pos = _count_at(raw, e, pos, 'layout.data_offset')
    return _doubles_at(raw, e, pos, 'data')[0]


# pose.pose: position (skipped), orientation; pose.covariance, twist.twist.linear (skipped);
# twist.twist.angular
_ODOM = {e: struct.Struct(e + '24x4d312x3d') for e in '<>'}


def odometry_fields(raw):
    """(stamp s, frame_id, child_frame_id, orientation xyzw, angular velocity) of a
    nav_msgs/Odometry (pose.pose.orientation, twist.twist.angular).
    """
    e = _endian(raw)
    stamp, frame, pos = _header(raw, e)
    child, pos = _string_at(raw, e, pos, 'child_frame_id')
    v = _doubles(raw, e, pos, _ODOM[e], 'pose .. twist.twist.angular')
    return stamp, frame, child, v[:4], v[4:]


_VEC3 = {e: struct.Struct(e + '3d') for e in '<>'}


def vector3_stamped_fields(raw):
    """(stamp s, frame_id, (x, y, z)) of a geometry_msgs/Vector3Stamped."""
    e = _endian(raw)
    stamp, frame, pos = _header(raw, e)
    return stamp, frame, _doubles(raw, e, pos, _VEC3[e], 'vector')


_ROTATION = {e: struct.Struct(e + '24x4d') for e in '<>'}   # Transform: translation, rotation
_ANGULAR = {e: struct.Struct(e + '24x3d') for e in '<>'}    # Twist: linear, angular


def _first(raw, e, pos, st, stride, what):
    """(values of the first element, position after) of a sequence of fixed-size structs of
    ``stride`` bytes, aligned to 8; CdrError if it is empty.
    """
    n, pos = _count_at(raw, e, pos, what)
    if n == 0:
        raise CdrError(f'{what} is empty (count at byte {pos - 4})')
    pos += _pad(pos, 8)
    _need(raw, pos + stride * n, what)
    return st.unpack_from(raw, pos), pos + stride * n


def reference_fields(raw):
    """(stamp s, rotation xyzw, angular velocity, angular acceleration) of a
    trajectory_msgs/MultiDOFJointTrajectory: points[0].transforms[0].rotation,
    points[0].velocities[0].angular and points[0].accelerations[0].angular.
    """
    e = _endian(raw)
    stamp, _, pos = _header(raw, e)
    _, pos = _strings_at(raw, e, pos, 'joint_names')
    n, pos = _count_at(raw, e, pos, 'points')
    if n == 0:
        raise CdrError(f'points is empty (count at byte {pos - 4})')
    q, pos = _first(raw, e, pos, _ROTATION[e], 56, 'points[0].transforms')
    w, pos = _first(raw, e, pos, _ANGULAR[e], 48, 'points[0].velocities')
    a, _ = _first(raw, e, pos, _ANGULAR[e], 48, 'points[0].accelerations')
    return stamp, q, w, a
