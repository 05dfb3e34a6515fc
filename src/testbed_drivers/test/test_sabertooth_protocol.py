"""Sabertooth protocol encoders/decoder against independent, hand-worked vectors.

Every expected byte string below is worked out by hand from the packet rules of the
Sabertooth 2x32 documentation (legacy packets, new Set/Get packets); the CRC-7/CRC-14
values are checked against an independent reference written here from the *mathematical*
definition of a reflected CRC (GF(2) polynomial division), not the shift-register loop the
code uses. Nothing here is the code's own output frozen into a test.
"""
import pytest

from testbed_drivers.sabertooth import crc as crcmod
from testbed_drivers.sabertooth import protocol as p
from testbed_drivers.sabertooth.config import SabertoothConfig


def h(text):
    """Bytes from a hex string with spaces."""
    return bytes.fromhex(text)


# ---------------------------------------------------------------------------------------
# Independent CRC reference (CRC7 init 0x7F poly 0x76 reflected, xorout 0x7F;
# CRC14 init 0x3FFF poly 0x22F0 reflected, xorout 0x3FFF).
# A reflected CRC-n with reflected polynomial P equals the normal CRC-n with generator
# G(x) = x^n + reverse_n(P) over the message bits taken LSB first, result bit-reversed:
#     crc = reverse_n((I(x) * x^L + M(x) * x^n) mod G(x)) ^ xorout,
# with L the number of message bits and I the (all-ones) initial register.
# ---------------------------------------------------------------------------------------
def _rev(v, n):
    return int(format(v, f'0{n}b')[::-1], 2)


def _gf2_mod(a, g):
    while a.bit_length() >= g.bit_length():
        a ^= g << (a.bit_length() - g.bit_length())
    return a


def ref_crc(data, n, poly_reflected):
    g = (1 << n) | _rev(poly_reflected, n)
    bits = ''.join(format(b, '08b')[::-1] for b in data)
    m = int(bits, 2) if bits else 0
    ones = (1 << n) - 1
    return _rev(_gf2_mod((ones << len(bits)) ^ (m << n), g), n) ^ ones


def ref_crc7(data):
    return ref_crc(data, 7, 0x76)


def ref_crc14(data):
    return ref_crc(data, 14, 0x22F0)


def test_reference_crc_generators():
    # 0x76 = 1110110b reflected over 7 bits -> 0110111b = 0x37: G7 = x^7+x^5+x^4+x^2+x+1.
    assert _rev(0x76, 7) == 0x37
    # 0x22F0 = 10 0010 1111 0000b reflected over 14 bits -> 00 0011 1101 0001b = 0x03D1.
    assert _rev(0x22F0, 14) == 0x03D1
    # Empty message: register stays all ones, ones ^ xorout = 0.
    assert ref_crc7(b'') == 0 == crcmod.crc7(b'')
    assert ref_crc14(b'') == 0 == crcmod.crc14(b'')


@pytest.mark.parametrize('data', [
    [0xF0, 0x28, 0x00], [0xF0, 0x29, 0x10], [0xF1, 0x28, 0x01], [0xF0, 0x28, 0x40],
    [0xF0, 0x49, 0x10], [0x00], [0xFF], list(range(256)),
])
def test_crc_matches_independent_reference(data):
    assert crcmod.crc7(data) == ref_crc7(data)
    assert crcmod.crc14(data) == ref_crc14(data)


def test_checksum7():
    # (130 + 0 + 64) = 194 = 0b1100_0010; & 0b0111_1111 = 0b0100_0010 = 66
    assert crcmod.checksum7([130, 0, 64]) == 66


# ---------------------------------------------------------------------------------------
# Legacy packets: [address, command, data, (address+command+data) & 0x7F]
# ---------------------------------------------------------------------------------------
def test_manual_example():
    # Manual (2x12 guide p.15/p.20): address 130, command 0, data 64 -> 82 00 40 42.
    assert p.encode_legacy(130, 0, 64) == h('82 00 40 42')


@pytest.mark.parametrize('frame,expected', [
    # M1 forward 100: 128+0+100 = 228 = 0xE4; & 0x7F = 0x64
    (lambda: p.encode_legacy_motor(128, 1, 100), '80 00 64 64'),
    # M1 backward 50 (cmd 1): 128+1+50 = 179 = 0xB3; & 0x7F = 0x33
    (lambda: p.encode_legacy_motor(128, 1, -50), '80 01 32 33'),
    # M2 forward 127 (cmd 4): 129+4+127 = 260 = 0x104; & 0x7F = 0x04
    (lambda: p.encode_legacy_motor(129, 2, 127), '81 04 7f 04'),
    # M2 backward 1 (cmd 5): 129+5+1 = 135 = 0x87; & 0x7F = 0x07
    (lambda: p.encode_legacy_motor(129, 2, -1), '81 05 01 07'),
    # M2 forward, over-range 300 is clamped to 127: same as above
    (lambda: p.encode_legacy_motor(129, 2, 300), '81 04 7f 04'),
    # M1 7-bit stop (cmd 6, data 64): 128+6+64 = 198 = 0xC6; & 0x7F = 0x46
    (lambda: p.encode_legacy_motor_7bit(128, 1, 0), '80 06 40 46'),
    # M2 7-bit full forward (cmd 7, data 64+63 = 127): 130+7+127 = 264 = 0x108 -> 0x08
    (lambda: p.encode_legacy_motor_7bit(130, 2, 63), '82 07 7f 08'),
    # M2 7-bit full reverse (cmd 7, data 0): 128+7+0 = 135 = 0x87 -> 0x07
    (lambda: p.encode_legacy_motor_7bit(128, 2, -64), '80 07 00 07'),
    # Serial timeout 0.1 s = 1 unit of 100 ms: 128+14+1 = 143 = 0x8F -> 0x0F
    (lambda: p.encode_legacy_timeout(128, 0.1), '80 0e 01 0f'),
    # Serial timeout 0.25 s -> ceil(2.5) = 3 units: 128+14+3 = 145 = 0x91 -> 0x11
    (lambda: p.encode_legacy_timeout(128, 0.25), '80 0e 03 11'),
    # Timeout off (0): 129+14+0 = 143 -> 0x0F
    (lambda: p.encode_legacy_timeout(129, 0.0), '81 0e 00 0f'),
    # Ramping (cmd 16) 1: 135+16+1 = 152 = 0x98 -> 0x18
    (lambda: p.encode_legacy(135, 16, 1), '87 10 01 18'),
])
def test_legacy_vectors(frame, expected):
    assert frame() == h(expected)


# ---------------------------------------------------------------------------------------
# New packets with checksum: address, command, data[0], sum(b0..b2) & 0x7F,
# data[1..], sum(data[1..]) & 0x7F.   'M' = 77 = 0x4D, '*' = 42 = 0x2A.
# ---------------------------------------------------------------------------------------
CHECKSUM_VECTORS = [
    # Set motor 128/M1 value 1024: flags 0; 128+40+0 = 168 = 0xA8 -> 0x28;
    # 1024 = 8*128 + 0 -> lo7 0x00, hi7 0x08; 0+8+77+1 = 86 = 0x56
    (lambda c: p.encode_motor(128, 1, 1024, c), '80 28 00 28 00 08 4d 01 56'),
    # Set motor 129/M2 value -2047: flags 1 (sign); 129+40+1 = 170 = 0xAA -> 0x2A;
    # 2047 = 15*128 + 127 -> 0x7F, 0x0F; 127+15+77+2 = 221 = 0xDD -> 0x5D
    (lambda c: p.encode_motor(129, 2, -2047, c), '81 28 01 2a 7f 0f 4d 02 5d'),
    # Set TIMEOUT 0.1 s = 100 ms on 'M','*': flags 0x40; 128+40+64 = 232 = 0xE8 -> 0x68;
    # 100 -> 0x64, 0x00; 100+0+77+42 = 219 = 0xDB -> 0x5B
    (lambda c: p.encode_set_timeout(128, 0.1, c), '80 28 40 68 64 00 4d 2a 5b'),
    # Set TIMEOUT infinite (-1): flags 0x41; 128+40+65 = 233 -> 0x69; 1 -> 0x01, 0x00;
    # 1+0+77+42 = 120 = 0x78
    (lambda c: p.encode_set_timeout(128, None, c), '80 28 41 69 01 00 4d 2a 78'),
    # KEEPALIVE: flags 0x10; 128+40+16 = 184 = 0xB8 -> 0x38; 0+0+77+42 = 119 = 0x77
    (lambda c: p.encode_keepalive(128, c), '80 28 10 38 00 00 4d 2a 77'),
    # SHUTDOWN 128/M1 on (2048 = 16*128): flags 0x20; 128+40+32 = 200 = 0xC8 -> 0x48;
    # 0x00, 0x10; 0+16+77+1 = 94 = 0x5E
    (lambda c: p.encode_shutdown(128, 1, True, c), '80 28 20 48 00 10 4d 01 5e'),
    # Get battery 128 ('M', 1): flags 0x10; 128+41+16 = 185 = 0xB9 -> 0x39; 77+1 = 78 = 0x4E
    (lambda c: p.encode_get(128, p.GET_BATTERY, p.TYPE_MOTOR, 1, c), '80 29 10 39 4d 01 4e'),
    # Get current 129/M2: flags 0x20; 129+41+32 = 202 = 0xCA -> 0x4A; 77+2 = 79 = 0x4F
    (lambda c: p.encode_get(129, p.GET_CURRENT, p.TYPE_MOTOR, 2, c), '81 29 20 4a 4d 02 4f'),
    # Get temperature 128/M1: flags 0x40; 128+41+64 = 233 = 0xE9 -> 0x69; 0x4E
    (lambda c: p.encode_get(128, p.GET_TEMPERATURE, p.TYPE_MOTOR, 1, c),
     '80 29 40 69 4d 01 4e'),
    # Reply (73 = 0x49) battery 240 (24.0 V): flags 0x10; 128+73+16 = 217 = 0xD9 -> 0x59;
    # 240 = 1*128 + 112 -> 0x70, 0x01; 112+1+77+1 = 191 = 0xBF -> 0x3F
    (lambda c: p.encode_reply(128, p.GET_BATTERY, p.TYPE_MOTOR, 1, 240, c),
     '80 49 10 59 70 01 4d 01 3f'),
]


@pytest.mark.parametrize('frame,expected', CHECKSUM_VECTORS)
def test_checksum_packet_vectors(frame, expected):
    assert frame(False) == h(expected)


# ---------------------------------------------------------------------------------------
# New packets with CRC: address | 0xF0 (128 -> 0xF0 = 128 + 112), check1 = crc7(b0..b2),
# tail = crc14(data[1..]) as lo7, hi7. Each CRC value below is from the GF(2) reference
# ref_crc7 / ref_crc14 above (asserted again in the test), not from the code.
# ---------------------------------------------------------------------------------------
CRC_VECTORS = [
    # Set 128/M1 1024: crc7(F0 28 00) = 0x0C; crc14(00 08 4D 01) = 0x0142 -> 0x42, 0x02
    (lambda c: p.encode_motor(128, 1, 1024, c), '7 f0 28 00', '14 00 08 4d 01',
     'f0 28 00 0c 00 08 4d 01 42 02'),
    # Set 129/M2 -2047: crc7(F1 28 01) = 0x5C; crc14(7F 0F 4D 02) = 0x1941 -> 0x41, 0x32
    (lambda c: p.encode_motor(129, 2, -2047, c), '7 f1 28 01', '14 7f 0f 4d 02',
     'f1 28 01 5c 7f 0f 4d 02 41 32'),
    # Set TIMEOUT 100 ms: crc7(F0 28 40) = 0x37; crc14(64 00 4D 2A) = 0x1830 -> 0x30, 0x30
    (lambda c: p.encode_set_timeout(128, 0.1, c), '7 f0 28 40', '14 64 00 4d 2a',
     'f0 28 40 37 64 00 4d 2a 30 30'),
    # Get battery 128: crc7(F0 29 10) = 0x2E; crc14(4D 01) = 0x1EE4 -> 0x64, 0x3D
    (lambda c: p.encode_get(128, p.GET_BATTERY, p.TYPE_MOTOR, 1, c), '7 f0 29 10', '14 4d 01',
     'f0 29 10 2e 4d 01 64 3d'),
    # Reply battery 240: crc7(F0 49 10) = 0x56; crc14(70 01 4D 01) = 0x1D09 -> 0x09, 0x3A
    (lambda c: p.encode_reply(128, p.GET_BATTERY, p.TYPE_MOTOR, 1, 240, c),
     '7 f0 49 10', '14 70 01 4d 01', 'f0 49 10 56 70 01 4d 01 09 3a'),
]


@pytest.mark.parametrize('frame,c7,c14,expected', CRC_VECTORS)
def test_crc_packet_vectors(frame, c7, c14, expected):
    exp = h(expected)
    # The literal vector is consistent with the independent reference ...
    head = h(c7[2:])
    body = h(c14[3:])
    assert exp[3] == ref_crc7(head)
    crc = ref_crc14(body)
    assert exp[-2:] == bytes([crc & 0x7F, crc >> 7])
    # ... and the encoder produces exactly it.
    assert frame(True) == exp


def test_every_crc_command_matches_reference_framing():
    """Each encoder (CRC) equals a frame built here from the documented layout and ref CRCs."""
    def ref_frame(addr, cmd, data):
        head = [addr + 112, cmd, data[0]]
        out = head + [ref_crc7(head)] + list(data[1:])
        c = ref_crc14(data[1:])
        return bytes(out + [c & 0x7F, (c >> 7) & 0x7F])

    for addr in (128, 129, 135):
        for ch in (1, 2):
            for v in (0, 1, -1, 127, 128, -2047, 2047, 16383, -16383):
                mag = abs(v)
                assert p.encode_motor(addr, ch, v) == ref_frame(
                    addr, 40, [int(v < 0), mag % 128, mag // 128, 77, ch])
            for t, bit in ((p.GET_BATTERY, 16), (p.GET_CURRENT, 32),
                           (p.GET_TEMPERATURE, 64)):
                assert p.encode_get(addr, t, p.TYPE_MOTOR, ch) == ref_frame(
                    addr, 41, [bit, 77, ch])
        assert p.encode_keepalive(addr) == ref_frame(addr, 40, [16, 0, 0, 77, 42])
        assert p.encode_set_timeout(addr, 0.3) == ref_frame(addr, 40, [64, 300 % 128,
                                                                       300 // 128, 77, 42])
        assert p.encode_shutdown(addr, 2, True) == ref_frame(addr, 40, [32, 0, 16, 77, 2])


def test_value_clamped_to_14_bits():
    # 20000 -> 16383 = 127*128 + 127 -> 7F 7F
    assert p.encode_motor(128, 1, 20000, False)[4:6] == h('7f 7f')


def test_encoder_errors_name_the_field():
    with pytest.raises(ValueError, match='address'):
        p.encode_legacy(127, 0, 0)
    with pytest.raises(ValueError, match='channel'):
        p.encode_motor(128, 3, 0)
    with pytest.raises(ValueError, match='data'):
        p.encode_legacy(128, 0, 128)
    with pytest.raises(ValueError, match='legacy command'):
        p.encode_legacy(128, 18, 0)


# ---------------------------------------------------------------------------------------
# Decoder on known frames
# ---------------------------------------------------------------------------------------
def test_decoder_parses_hand_vectors():
    dec = p.PacketDecoder()
    stream = h('82 00 40 42') + h('f0 28 00 0c 00 08 4d 01 42 02') + \
        h('81 28 01 2a 7f 0f 4d 02 5d') + h('f0 29 10 2e 4d 01 64 3d') + \
        h('80 49 10 59 70 01 4d 01 3f')
    pk = dec.feed(stream)
    assert [x.kind for x in pk] == ['legacy', 'set', 'set', 'get', 'reply']
    assert (pk[0].address, pk[0].command, pk[0].data) == (130, 0, 64)
    assert (pk[1].address, pk[1].crc, pk[1].value, pk[1].number) == (128, True, 1024, 1)
    assert (pk[2].address, pk[2].crc, pk[2].value, pk[2].number) == (129, False, -2047, 2)
    assert (pk[3].subtype, pk[3].target, pk[3].number) == (p.GET_BATTERY, 77, 1)
    assert (pk[4].subtype, pk[4].value) == (p.GET_BATTERY, 240)
    assert [x.offset for x in pk] == [0, 4, 14, 23, 31]
    assert dec.bad_check == 0


def test_decoder_rejects_bad_crc_and_names_offset():
    dec = p.PacketDecoder()
    good = h('f0 28 00 0c 00 08 4d 01 42 02')
    bad = bytearray(good)
    bad[4] ^= 0x01          # value byte changed, CRC-14 no longer matches
    pk = dec.feed(b'\x00\x01' + bytes(bad) + good)
    assert [(x.raw, x.offset) for x in pk] == [(good, 12)]
    assert dec.bad_check == 1
    assert any('CRC-14' in e and 'byte offset 2' in e for e in dec.errors)


def test_decoder_rejects_bad_legacy_checksum():
    dec = p.PacketDecoder()
    assert dec.feed(h('82 00 40 43')) == []
    assert dec.bad_check == 1
    assert dec.feed(h('82 00 40 42'))[0].data == 64


# ---------------------------------------------------------------------------------------
# Configuration validation: ValueError naming the parameter
# ---------------------------------------------------------------------------------------
@pytest.mark.parametrize('kwargs,param', [
    (dict(wheel_addresses=[127, 128, 129]), 'wheel_addresses'),
    (dict(wheel_addresses=[128, 128, 136]), 'wheel_addresses'),
    (dict(protocol='foo'), 'protocol'),
    (dict(wheel_addresses=[128, 128, 128], wheel_channels=[1, 2, 1]), 'wheel_channels'),
    (dict(wheel_addresses=[128, 129], wheel_channels=[1, 1]), 'wheel_addresses'),
    (dict(baud=57600), 'baud'),
    (dict(wheel_channels=[1, 3, 1]), 'wheel_channels'),
    (dict(wheel_signs=[1, 0.5, 1]), 'wheel_signs'),
    (dict(compensation_mode='magic'), 'compensation_mode'),
    (dict(protocol='legacy', compensation_mode='battery'), 'compensation_mode'),
    (dict(rate_hz=100.0, serial_timeout_s=0.015), 'serial_timeout_s'),
    (dict(voltage_limit_v=float('nan')), 'voltage_limit_v'),
    # 9600 baud / (10 bits * 10 bytes * 3 wheels) = 32 Hz < 100 Hz
    (dict(baud=9600, rate_hz=100.0), 'rate_hz'),
])
def test_config_errors_name_parameter(kwargs, param):
    with pytest.raises(ValueError) as info:
        SabertoothConfig(**kwargs).validate()
    assert str(info.value).startswith(param + ':')


def test_default_config_valid():
    cfg = SabertoothConfig().validate()
    assert cfg.addresses == [128, 129] and cfg.use_crc
