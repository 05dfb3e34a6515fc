"""Sensor-link message layouts (protocol version 1), encode and decode.

A frame before COBS is ``header | payload | crc``::

    offset 0  u8   protocol version (PROTOCOL_VERSION)
    offset 1  u8   message type (HELLO, IMU, ENCODERS, STATUS)
    offset 2  u16  sequence number (one counter for all frames, wraps 65535 -> 0)
    offset 4  u32  MCU timestamp, microseconds since boot (micros(), wraps after ~71.6 min)
    offset 8  ...  payload (fixed length per type and version)
    end-2     u16  CRC-16/CCITT-FALSE over offsets 0 .. end-3

All multi-byte fields are little-endian except the raw HMC5883L registers inside the IMU
payload, which are copied as read from the chip (big-endian, X-Z-Y order). The byte-level
specification with worked examples is docs/sensor-link-protocol.md; keep both in step (and
firmware/lib/sensor_link.h).
"""
import struct
from typing import NamedTuple, Tuple, Union

from .cobs import cobs_encode
from .crc16 import crc16_ccitt_false

PROTOCOL_VERSION = 1

HELLO = 0x01
IMU = 0x02
ENCODERS = 0x03
STATUS = 0x04

HEADER = struct.Struct('<BBHI')
CRC = struct.Struct('<H')
HEADER_SIZE = HEADER.size  # 8
CRC_SIZE = CRC.size  # 2
MIN_FRAME_SIZE = HEADER_SIZE + CRC_SIZE

# Hello flags
HELLO_FLAG_BOOT = 0x01  # first hello since MCU reset (counts and sequence restart at 0)
HELLO_FLAG_HW_QUADRATURE = 0x02  # encoders counted by hardware quadrature counters

# IMU flags
IMU_FLAG_MAG_FRESH = 0x01  # the HMC5883L registers hold a new measurement since the last frame
IMU_FLAG_GYRO_I2C_ERROR = 0x02  # L3G4200D read failed: gyro bytes invalid
IMU_FLAG_ACCEL_I2C_ERROR = 0x04  # ADXL345 read failed: accel bytes invalid
IMU_FLAG_MAG_I2C_ERROR = 0x08  # HMC5883L read failed: mag bytes invalid
IMU_FLAGS_DEFINED = 0x0F


class FrameError(ValueError):
    """A frame that cannot be accepted; ``kind`` classifies it, ``offset`` locates it."""

    def __init__(self, kind: str, message: str, offset: int = -1):
        super().__init__(message)
        self.kind = kind
        self.offset = offset


class Hello(NamedTuple):
    """Hello/configuration frame, sent at boot (flag BOOT) and then once per second."""

    fw_major: int
    fw_minor: int
    fw_patch: int
    flags: int
    l3g_who_am_i: int  # L3G4200D WHO_AM_I (0x0F), expect 0xD3
    adxl_devid: int  # ADXL345 DEVID (0x00), expect 0xE5
    hmc_id: bytes  # HMC5883L ID A/B/C (0x0A-0x0C), expect b'H43'
    l3g_ctrl_reg1: int  # read back after init: ODR/bandwidth/power
    l3g_ctrl_reg4: int  # BDU/BLE/full scale
    adxl_bw_rate: int  # ODR code
    adxl_data_format: int  # FULL_RES/justify/range
    hmc_cra: int  # averaging/ODR/bias
    hmc_crb: int  # gain
    hmc_mode: int  # 0 = continuous
    counts_per_rev: int  # quadrature counts (x4) per wheel revolution
    imu_period_us: int  # IMU frame period
    encoder_period_us: int  # encoder frame period


class ImuSample(NamedTuple):
    """One raw IMU sample: register values as read, in CHIP axes (converted by gy80.py)."""

    gyro_counts: Tuple[int, int, int]  # L3G4200D OUT_X/Y/Z (int16, little-endian on the wire)
    accel_counts: Tuple[int, int, int]  # ADXL345 DATAX/Y/Z (int16, little-endian on the wire)
    mag_counts: Tuple[int, int, int]  # HMC5883L X, Y, Z (int16; wire order X, Z, Y big-endian)
    gyro_status: int  # L3G4200D STATUS_REG (0x27) read with the sample
    flags: int  # IMU_FLAG_*


class EncoderCounts(NamedTuple):
    """Three int32 quadrature counts, latched together at the frame timestamp."""

    counts: Tuple[int, int, int]


class Status(NamedTuple):
    """Health counters (cumulative since boot) and loop timing since the previous status."""

    i2c_errors: int
    loop_overruns: int
    missed_quadrature: Tuple[int, int, int]  # illegal quadrature transitions per wheel
    tx_dropped: int  # frames not sent because the serial TX buffer was full
    loop_time_mean_us: int
    loop_time_max_us: int


Message = Union[Hello, ImuSample, EncoderCounts, Status]


class Frame(NamedTuple):
    """A decoded, CRC-checked frame."""

    msg_type: int
    seq: int
    t_us: int
    msg: Message


_HELLO = struct.Struct('<BBBBBB3sBBBBBBBIII')
_IMU_LE = struct.Struct('<hhhhhh6sBB')
_MAG_BE = struct.Struct('>hhh')
_ENC = struct.Struct('<iii')
_STATUS = struct.Struct('<IIIIIIHH')

PAYLOAD_SIZE = {HELLO: _HELLO.size, IMU: _IMU_LE.size, ENCODERS: _ENC.size, STATUS: _STATUS.size}
MAX_FRAME_SIZE = HEADER_SIZE + max(PAYLOAD_SIZE.values()) + CRC_SIZE
TYPE_NAMES = {HELLO: 'hello', IMU: 'imu', ENCODERS: 'encoders', STATUS: 'status'}


def _payload(msg: Message) -> Tuple[int, bytes]:
    if isinstance(msg, ImuSample):
        gx, gy, gz = msg.gyro_counts
        ax, ay, az = msg.accel_counts
        mx, my, mz = msg.mag_counts
        return IMU, _IMU_LE.pack(gx, gy, gz, ax, ay, az, _MAG_BE.pack(mx, mz, my),
                                 msg.gyro_status, msg.flags)
    if isinstance(msg, EncoderCounts):
        return ENCODERS, _ENC.pack(*msg.counts)
    if isinstance(msg, Hello):
        return HELLO, _HELLO.pack(*msg)
    if isinstance(msg, Status):
        return STATUS, _STATUS.pack(msg.i2c_errors, msg.loop_overruns, *msg.missed_quadrature,
                                    msg.tx_dropped, msg.loop_time_mean_us, msg.loop_time_max_us)
    raise TypeError(f'not a sensor-link message: {type(msg).__name__}')


def encode_frame(msg: Message, seq: int, t_us: int) -> bytes:
    """Return the frame bytes before COBS (header, payload, CRC) for ``msg``."""
    if not 0 <= seq <= 0xFFFF:
        raise ValueError(f'sequence number {seq} outside u16')
    if not 0 <= t_us <= 0xFFFFFFFF:
        raise ValueError(f'timestamp {t_us} us outside u32')
    msg_type, payload = _payload(msg)
    body = HEADER.pack(PROTOCOL_VERSION, msg_type, seq, t_us) + payload
    return body + CRC.pack(crc16_ccitt_false(body))


def encode_wire(msg: Message, seq: int, t_us: int) -> bytes:
    """Return the bytes on the wire for ``msg``: COBS(frame) followed by the 0x00 delimiter."""
    return cobs_encode(encode_frame(msg, seq, t_us)) + b'\x00'


def _decode_imu(p: bytes) -> ImuSample:
    gx, gy, gz, ax, ay, az, mag, status, flags = _IMU_LE.unpack(p)
    mx, mz, my = _MAG_BE.unpack(mag)
    return ImuSample((gx, gy, gz), (ax, ay, az), (mx, my, mz), status, flags)


def _decode_encoders(p: bytes) -> EncoderCounts:
    return EncoderCounts(_ENC.unpack(p))


def _decode_hello(p: bytes) -> Hello:
    return Hello._make(_HELLO.unpack(p))


def _decode_status(p: bytes) -> Status:
    i2c, overruns, q0, q1, q2, dropped, mean, mx = _STATUS.unpack(p)
    return Status(i2c, overruns, (q0, q1, q2), dropped, mean, mx)


_DECODERS = {
    IMU: (PAYLOAD_SIZE[IMU], _decode_imu),
    ENCODERS: (PAYLOAD_SIZE[ENCODERS], _decode_encoders),
    HELLO: (PAYLOAD_SIZE[HELLO], _decode_hello),
    STATUS: (PAYLOAD_SIZE[STATUS], _decode_status),
}


def decode_frame(frame: bytes) -> Frame:
    """Check and decode one frame (COBS already removed). Raises :class:`FrameError`.

    Checks, in order: minimum length, CRC (over everything before the last two bytes), protocol
    version, message type, payload length for that type.
    """
    n = len(frame)
    if n < MIN_FRAME_SIZE:
        raise FrameError('length', f'frame of {n} bytes is shorter than the {MIN_FRAME_SIZE}-byte'
                         ' header + CRC', n)
    crc_rx = frame[n - 2] | (frame[n - 1] << 8)
    crc = crc16_ccitt_false(frame[:n - 2])
    if crc != crc_rx:
        raise FrameError('crc', f'CRC mismatch at offset {n - 2}: frame says 0x{crc_rx:04X}, '
                         f'computed 0x{crc:04X}', n - 2)
    version, msg_type, seq, t_us = HEADER.unpack_from(frame)
    if version != PROTOCOL_VERSION:
        raise FrameError('version', f'protocol version {version} at offset 0, this driver '
                         f'speaks {PROTOCOL_VERSION}', 0)
    entry = _DECODERS.get(msg_type)
    if entry is None:
        raise FrameError('type', f'unknown message type 0x{msg_type:02X} at offset 1', 1)
    size, decoder = entry
    if n - MIN_FRAME_SIZE != size:
        raise FrameError('length', f'{TYPE_NAMES[msg_type]} payload at offset {HEADER_SIZE} is '
                         f'{n - MIN_FRAME_SIZE} bytes, expected {size}', HEADER_SIZE)
    return Frame(msg_type, seq, t_us, decoder(frame[HEADER_SIZE:n - 2]))
