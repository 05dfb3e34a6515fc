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


def imu_fields(raw):
    """(stamp s, frame_id, orientation xyzw, angular velocity) of a sensor_msgs/Imu."""
    c = _Cursor(raw)
    stamp, frame = c.header()
    o = c.unpack('4d', 32, 8)
    c.unpack('9d', 72, 8)
    w = c.unpack('3d', 24, 8)
    return stamp, frame, o, w


def joint_state_fields(raw):
    """(stamp s, names, velocities) of a sensor_msgs/JointState."""
    c = _Cursor(raw)
    stamp, _ = c.header()
    (n,) = c.unpack('I', 4, 4)
    names = [c.string() for _ in range(n)]
    c.doubles()                           # position
    return stamp, names, c.doubles()


def float64_array_data(raw):
    """data of a std_msgs/Float64MultiArray."""
    c = _Cursor(raw)
    (n,) = c.unpack('I', 4, 4)
    for _ in range(n):                    # layout.dim: label, size, stride
        c.string()
        c.unpack('II', 8, 4)
    c.unpack('I', 4, 4)                   # layout.data_offset
    return c.doubles()
