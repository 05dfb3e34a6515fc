"""The few fields the replay harness needs, read straight from serialized CDR.

Why by hand: rosbags' generic deserializer builds every field of a message (an Imu's three
covariance arrays included) and costs about 15 us a message here; the replay harness needs the
stamp, frame id, orientation and rates of ``sensor_msgs/Imu``, the names and velocities of
``sensor_msgs/JointState`` and the data of ``std_msgs/Float64MultiArray``, which ``struct``
reads in 1-3 us. Layout: XCDR1 (what ROS 2 Jazzy's Fast DDS writes and rosbag2 stores): a 4-byte
encapsulation header (0x00 0x01 for little endian, 0x00 0x00 for big endian), then the fields
in order, each aligned to its size counted from the end of that header; strings are a uint32
length including the terminating NUL, then the bytes; sequences a uint32 count, then the
elements. ``test/bags/test_cdr_fields.py`` checks every reader against rosbags' deserializer.
"""
import struct


class CdrError(ValueError):
    """The bytes are not a message of the expected layout."""


def _endian(raw):
    if len(raw) < 4 or raw[0] != 0 or raw[1] not in (0, 1):
        raise CdrError(f'not a CDR message (header {bytes(raw[:4]).hex()})')
    return '<' if raw[1] == 1 else '>'


class _Cursor:
    __slots__ = ('raw', 'pos', 'e')

    def __init__(self, raw):
        self.e = _endian(raw)
        self.raw = raw
        self.pos = 4

    def align(self, n):
        off = (self.pos - 4) % n
        if off:
            self.pos += n - off

    def unpack(self, fmt, size, align):
        self.align(align)
        p = self.pos
        self.pos = p + size
        if self.pos > len(self.raw):
            raise CdrError(f'message ends at byte {len(self.raw)}, needs {self.pos}')
        return struct.unpack_from(self.e + fmt, self.raw, p)

    def string(self):
        (n,) = self.unpack('I', 4, 4)
        p = self.pos
        self.pos = p + n
        if self.pos > len(self.raw) or n == 0:
            raise CdrError(f'bad string length {n} at byte {p - 4}')
        return bytes(self.raw[p:p + n - 1]).decode('utf-8')

    def doubles(self):
        (n,) = self.unpack('I', 4, 4)
        return list(self.unpack(f'{n}d', 8 * n, 8)) if n else []

    def header(self):
        sec, nanosec = self.unpack('iI', 8, 4)
        return sec + nanosec * 1e-9, self.string()


def _pad(pos, n):
    """Padding before a field of size ``n`` at byte ``pos`` (counted from the message start,
    alignment from the end of the 4-byte header)."""
    return -(pos - 4) % n


_U32 = {'<': struct.Struct('<I'), '>': struct.Struct('>I')}
_STAMP = {'<': struct.Struct('<iII'), '>': struct.Struct('>iII')}   # sec, nanosec, len(frame)


def _header(raw, e):
    """(stamp s, frame_id, position after the header) of a message starting with a Header."""
    if len(raw) < 16:
        raise CdrError(f'message ends at byte {len(raw)}, needs 16')
    sec, nanosec, n = _STAMP[e].unpack_from(raw, 4)
    end = 16 + n
    if n == 0 or end > len(raw):
        raise CdrError(f'bad string length {n} at byte 12')
    return sec + nanosec * 1e-9, bytes(raw[16:end - 1]).decode('utf-8'), end


_IMU = {e: struct.Struct(e + '4d72x3d') for e in '<>'}   # orientation, covariance, rates


def imu_fields(raw):
    """(stamp s, frame_id, orientation xyzw, angular velocity) of a sensor_msgs/Imu."""
    e = _endian(raw)
    stamp, frame, pos = _header(raw, e)
    pos += _pad(pos, 8)
    if pos + 128 > len(raw):
        raise CdrError(f'message ends at byte {len(raw)}, needs {pos + 128}')
    v = _IMU[e].unpack_from(raw, pos)
    return stamp, frame, v[:4], v[4:]


def _doubles_at(raw, e, pos, what):
    """(list of float64, position after) of a sequence<double> whose count is at ``pos``."""
    pos += _pad(pos, 4)
    if pos + 4 > len(raw):
        raise CdrError(f'message ends at byte {len(raw)}, needs {pos + 4} ({what})')
    (n,) = _U32[e].unpack_from(raw, pos)
    pos += 4
    if n:
        pos += _pad(pos, 8)
    end = pos + 8 * n
    if end > len(raw):
        raise CdrError(f'message ends at byte {len(raw)}, needs {end} ({what})')
    return list(struct.unpack_from(f'{e}{n}d', raw, pos)), end


def joint_state_fields(raw):
    """(stamp s, names, velocities) of a sensor_msgs/JointState."""
    e = _endian(raw)
    stamp, _, pos = _header(raw, e)
    u32 = _U32[e]
    size = len(raw)
    pos += _pad(pos, 4)
    if pos + 4 > size:
        raise CdrError(f'message ends at byte {size}, needs {pos + 4} (name)')
    (n,) = u32.unpack_from(raw, pos)
    pos += 4
    names = []
    for _ in range(n):
        pos += _pad(pos, 4)
        if pos + 4 > size:
            raise CdrError(f'message ends at byte {size}, needs {pos + 4} (name)')
        (k,) = u32.unpack_from(raw, pos)
        end = pos + 4 + k
        if k == 0 or end > size:
            raise CdrError(f'bad string length {k} at byte {pos}')
        names.append(bytes(raw[pos + 4:end - 1]).decode('utf-8'))
        pos = end
    _, pos = _doubles_at(raw, e, pos, 'position')
    velocity, _ = _doubles_at(raw, e, pos, 'velocity')
    return stamp, names, velocity


def float64_array_data(raw):
    """data of a std_msgs/Float64MultiArray."""
    c = _Cursor(raw)
    (n,) = c.unpack('I', 4, 4)
    for _ in range(n):                    # layout.dim: label, size, stride
        c.string()
        c.unpack('II', 8, 4)
    c.unpack('I', 4, 4)                   # layout.data_offset
    return c.doubles()
