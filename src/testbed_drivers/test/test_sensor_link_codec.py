"""Sensor link framing: COBS and CRC-16 standard vectors, hand-built frames, parser properties.

The frame vectors below are worked out by hand from docs/sensor-link-protocol.md (field by
field, little-endian, HMC5883L big-endian X-Z-Y); the CRC values are the ones the independent C
implementation (firmware/test/test_vectors.c) computes for the same bytes.
"""
import struct

from hypothesis import given, settings, strategies as st
import pytest

from testbed_drivers.sensor_link import messages as m
from testbed_drivers.sensor_link.cobs import cobs_decode, cobs_encode, CobsError
from testbed_drivers.sensor_link.crc16 import (crc16_ccitt_false,
                                               crc16_ccitt_false_reference)
from testbed_drivers.sensor_link.parser import FrameParser

H = bytes.fromhex

# ---- COBS: Wikipedia / Cheshire-Baker examples, plus 254-byte block boundaries
COBS_VECTORS = [
    (H('00'), H('01 01')),
    (H('00 00'), H('01 01 01')),
    (H('11 22 00 33'), H('03 11 22 02 33')),
    (H('11 22 33 44'), H('05 11 22 33 44')),
    (H('11 00 00 00'), H('02 11 01 01 01')),
    (b'', H('01')),
    (bytes(range(1, 255)), H('FF') + bytes(range(1, 255))),  # 254 non-zero bytes: one block
    (bytes(range(0, 255)), H('01 FF') + bytes(range(1, 255))),  # 00 then 254 non-zero
    (bytes(range(1, 256)), H('FF') + bytes(range(1, 255)) + H('02 FF')),  # 255 non-zero
    (bytes(range(2, 256)) + H('00'), H('FF') + bytes(range(2, 256)) + H('01 01')),
    (bytes(range(3, 256)) + H('00 01'), H('FE') + bytes(range(3, 256)) + H('02 01')),
]


@pytest.mark.parametrize('raw,encoded', COBS_VECTORS)
def test_cobs_standard_vectors(raw, encoded):
    assert cobs_encode(raw) == encoded
    assert cobs_decode(encoded) == raw


def test_cobs_decode_errors_name_offset():
    with pytest.raises(CobsError, match='offset 0'):
        cobs_decode(H('05 11 22'))  # code 5 needs 4 data bytes
    with pytest.raises(CobsError, match='zero byte at offset 2'):
        cobs_decode(H('03 11 00'))


def test_crc16_check_value():
    assert crc16_ccitt_false(b'123456789') == 0x29B1
    assert crc16_ccitt_false_reference(b'123456789') == 0x29B1
    assert crc16_ccitt_false(b'') == 0xFFFF


@given(st.binary(max_size=300))
def test_crc_fast_path_equals_reference(data):
    assert crc16_ccitt_false(data) == crc16_ccitt_false_reference(data)


@given(st.binary(max_size=600))
def test_cobs_roundtrip_and_no_zero(data):
    enc = cobs_encode(data)
    assert 0 not in enc
    assert len(enc) <= len(data) + 1 + len(data) // 254
    assert cobs_decode(enc) == data


# ---- hand-built frames (spec section "Worked examples") --------------------------------------
ENCODER_FRAME = H(
    '01'           # version 1
    '03'           # type ENCODERS
    '02 01'        # seq 0x0102 LE
    '0D 0C 0B 0A'  # t_us 0x0A0B0C0D LE
    '01 00 00 00'  # count 0 = +1
    'FF FF FF FF'  # count 1 = -1
    '78 56 34 12'  # count 2 = 0x12345678
    'DB DF')       # CRC 0xDFDB LE
ENCODER_WIRE = H(
    '0A 01 03 02 01 0D 0C 0B 0A 01'  # 9 bytes then the zero at offset 9
    '01'                             # zero at offset 10
    '01'                             # zero at offset 11
    '0B FF FF FF FF 78 56 34 12 DB DF'  # last 10 bytes, no implied zero
    '00')                            # delimiter

IMU_FRAME = H(
    '01 02 05 00 88 13 00 00'  # v1, IMU, seq 5, t 5000 us
    'E8 03 18 FC 00 00'        # L3G4200D OUT_X_L..OUT_Z_H: +1000, -1000, 0 (LE)
    '10 00 F0 FF 00 01'        # ADXL345 DATAX0..DATAZ1: +16, -16, +256 (LE)
    '01 23 04 56 FF FE'        # HMC5883L 0x03..0x08 BE X-Z-Y: X=0x0123, Z=0x0456, Y=-2
    '0F'                       # L3G STATUS_REG: XYZ new data
    '01'                       # flags: MAG_FRESH
    'F6 0F')                   # CRC 0x0FF6
IMU_WIRE = H('04 01 02 05 03 88 13 01 05 E8 03 18 FC 01 02 10 03 F0 FF'
             '0C 01 01 23 04 56 FF FE 0F 01 F6 0F 00')

HELLO_FRAME = H(
    '01 01 00 00 00 00 00 00'  # v1, HELLO, seq 0, t 0
    '01 00 00'                 # firmware 1.0.0
    '03'                       # flags BOOT | HW_QUADRATURE
    'D3 E5 48 34 33'           # WHO_AM_I 0xD3, DEVID 0xE5, 'H43'
    '6F 80 0B 08 18 20 00'     # CTRL_REG1 CTRL_REG4 BW_RATE DATA_FORMAT CRA CRB MODE
    '00 10 00 00'              # counts_per_rev 4096
    '88 13 00 00 88 13 00 00'  # imu / encoder period 5000 us
    '4B F4')                   # CRC 0xF44B
HELLO_WIRE = H('03 01 01 01 01 01 01 01 02 01 01 0D 03 D3 E5 48 34 33 6F 80 0B 08 18 20'
               '01 02 10 01 03 88 13 01 03 88 13 01 03 4B F4 00')

STATUS_FRAME = H(
    '01 04 FF FF F0 FF FF FF'  # v1, STATUS, seq 65535, t 0xFFFFFFF0 (16 us before the wrap)
    '02 00 00 00'              # i2c_errors 2
    '01 00 00 00'              # loop_overruns 1
    '03 00 00 00 00 00 00 00 00 01 00 00'  # missed quadrature 3, 0, 256
    '00 00 00 00'              # tx_dropped 0
    '52 03 B0 04'              # loop time mean 850 us, max 1200 us
    '8C 45')                   # CRC 0x458C
STATUS_WIRE = H('0A 01 04 FF FF F0 FF FF FF 02 01 01 02 01 01 01 02 03 01 01 01 01 01 01 01'
                '02 01 01 01 01 01 01 07 52 03 B0 04 8C 45 00')

FRAME_VECTORS = [
    (m.EncoderCounts((1, -1, 0x12345678)), 0x0102, 0x0A0B0C0D, ENCODER_FRAME, ENCODER_WIRE),
    (m.ImuSample((1000, -1000, 0), (16, -16, 256), (0x123, -2, 0x456), 0x0F, 0x01), 5, 5000,
     IMU_FRAME, IMU_WIRE),
    (m.Hello(1, 0, 0, 3, 0xD3, 0xE5, b'H43', 0x6F, 0x80, 0x0B, 0x08, 0x18, 0x20, 0x00, 4096,
             5000, 5000), 0, 0, HELLO_FRAME, HELLO_WIRE),
    (m.Status(2, 1, (3, 0, 256), 0, 850, 1200), 0xFFFF, 0xFFFFFFF0, STATUS_FRAME, STATUS_WIRE),
]


@pytest.mark.parametrize('msg,seq,t_us,frame,wire', FRAME_VECTORS)
def test_frame_vectors(msg, seq, t_us, frame, wire):
    assert crc16_ccitt_false_reference(frame[:-2]) == struct.unpack('<H', frame[-2:])[0]
    assert m.encode_frame(msg, seq, t_us) == frame
    assert m.encode_wire(msg, seq, t_us) == wire
    assert cobs_encode(frame) + b'\x00' == wire
    decoded = m.decode_frame(frame)
    assert decoded == m.Frame(frame[1], seq, t_us, msg)


def test_decode_rejections_name_offsets():
    bad_crc = bytearray(ENCODER_FRAME)
    bad_crc[9] ^= 0x01
    with pytest.raises(m.FrameError, match='CRC mismatch at offset 20') as exc:
        m.decode_frame(bytes(bad_crc))
    assert exc.value.kind == 'crc'

    def with_crc(body):
        return body + struct.pack('<H', crc16_ccitt_false(body))

    with pytest.raises(m.FrameError, match='version 2 at offset 0'):
        m.decode_frame(with_crc(b'\x02' + ENCODER_FRAME[1:-2]))
    with pytest.raises(m.FrameError, match='type 0x7F at offset 1'):
        m.decode_frame(with_crc(b'\x01\x7f' + ENCODER_FRAME[2:-2]))
    with pytest.raises(m.FrameError, match='payload at offset 8 is 11 bytes, expected 12'):
        m.decode_frame(with_crc(ENCODER_FRAME[:-3]))
    with pytest.raises(m.FrameError, match='shorter'):
        m.decode_frame(H('01 03 00'))


# ---- round trip for every message type -------------------------------------------------------
u8 = st.integers(0, 0xFF)
u16 = st.integers(0, 0xFFFF)
u32 = st.integers(0, 0xFFFFFFFF)
i16x3 = st.tuples(*[st.integers(-32768, 32767)] * 3)
i32x3 = st.tuples(*[st.integers(-2 ** 31, 2 ** 31 - 1)] * 3)
MESSAGES = st.one_of(
    st.builds(m.ImuSample, i16x3, i16x3, i16x3, u8, u8),
    st.builds(m.EncoderCounts, i32x3),
    st.builds(m.Hello, u8, u8, u8, u8, u8, u8, st.binary(min_size=3, max_size=3), u8, u8, u8,
              u8, u8, u8, u8, u32, u32, u32),
    st.builds(m.Status, u32, u32, st.tuples(u32, u32, u32), u32, u16, u16),
)


@given(MESSAGES, u16, u32)
def test_encode_decode_identity(msg, seq, t_us):
    frames = FrameParser().feed(b'\x00' + m.encode_wire(msg, seq, t_us))
    assert len(frames) == 1
    assert frames[0].msg == msg and frames[0].seq == seq and frames[0].t_us == t_us
    assert m.decode_frame(m.encode_frame(msg, seq, t_us)).msg == msg


# ---- parser properties -----------------------------------------------------------------------
def _valid_chunks(stream: bytes):
    """Independent check: every 0x00-delimited chunk that decodes and passes the CRC."""
    out = []
    for chunk in stream.split(b'\x00')[:-1]:
        try:
            raw = cobs_decode(chunk)
        except CobsError:
            continue
        if len(raw) >= 10 and crc16_ccitt_false_reference(raw[:-2]) == raw[-2] | raw[-1] << 8:
            out.append(raw)
    return out


@settings(max_examples=300)
@given(st.binary(max_size=2000), st.lists(st.integers(1, 64), max_size=40))
def test_parser_arbitrary_bytes_never_raise_never_bad_crc(stream, cuts):
    parser = FrameParser()
    frames = []
    pos = 0
    for n in cuts:
        frames += parser.feed(stream[pos:pos + n])
        pos += n
    frames += parser.feed(stream[pos:])
    valid = _valid_chunks(b'\x00' + stream)
    for f in frames:
        assert m.encode_frame(f.msg, f.seq, f.t_us) in valid


@settings(max_examples=200)
@given(st.binary(max_size=300), st.lists(MESSAGES, min_size=1, max_size=5), st.booleans())
def test_parser_resyncs_at_next_delimiter(garbage, msgs, split):
    wire = b''.join(m.encode_wire(msg, i, 1000 * i) for i, msg in enumerate(msgs))
    stream = garbage + b'\x00' + wire
    parser = FrameParser()
    if split:
        frames = [f for b in stream for f in parser.feed(bytes([b]))]
    else:
        frames = parser.feed(stream)
    assert [f.msg for f in frames][-len(msgs):] == msgs
    # Whatever the garbage decoded to can only be frames with a valid CRC.
    assert len(frames) - len(msgs) <= len(_valid_chunks(b'\x00' + garbage + b'\x00'))


@settings(max_examples=200)
@given(st.lists(MESSAGES, min_size=2, max_size=8), st.data())
def test_corrupted_frames_are_dropped_not_misread(msgs, data):
    wires = [m.encode_wire(msg, i, i) for i, msg in enumerate(msgs)]
    victim = data.draw(st.integers(0, len(wires) - 1))
    w = bytearray(wires[victim])
    pos = data.draw(st.integers(0, len(w) - 2))
    w[pos] ^= data.draw(st.integers(1, 255))
    wires[victim] = bytes(w)
    parser = FrameParser()
    frames = parser.feed(b'\x00' + b''.join(wires))
    # One flipped byte: that frame (and at most the next if the flip created or removed a
    # delimiter) is lost; every frame that comes out is one that was sent, unchanged.
    sent = {(i, msg) for i, msg in enumerate(msgs)}
    assert all((f.seq, f.msg) in sent for f in frames)
    assert victim not in [f.seq for f in frames]
    assert len(frames) >= len(msgs) - 2
    assert parser.stats.error_total >= 1


def test_parser_counts_and_overflow():
    parser = FrameParser(max_encoded_size=64)
    good = m.encode_wire(m.EncoderCounts((1, 2, 3)), 7, 70)
    # Partial frame at start-up is discarded without an error.
    frames = parser.feed(good[5:] + good)
    assert [f.seq for f in frames] == [7]
    assert parser.stats.error_total == 0 and parser.stats.sync_discarded_bytes > 0
    frames = parser.feed(b'\x55' * 100 + b'\x00' + good)  # overflow, then resync
    assert [f.seq for f in frames] == [7]
    assert parser.stats.errors['overflow'] == 1
    frames = parser.feed(b'\x55' * 30 + b'\x00' + good)  # bad COBS/CRC garbage
    assert [f.seq for f in frames] == [7]
    assert parser.stats.error_total == 2
