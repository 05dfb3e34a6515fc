"""Property tests (hypothesis) of the virtual Sabertooth's parser and the encoders."""
from hypothesis import given, settings, strategies as st

from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth
from testbed_drivers.sabertooth import protocol as p

FAST = settings(max_examples=300, deadline=None)


# Independent checks from the documented packet rules (same GF(2) definition as
# test_sabertooth_protocol).
def _rev(v, n):
    return int(format(v, f'0{n}b')[::-1], 2)


def _ref_crc(data, n, poly):
    g = (1 << n) | _rev(poly, n)
    bits = ''.join(format(b, '08b')[::-1] for b in data)
    a = ((1 << n) - 1) << len(bits) ^ ((int(bits, 2) if bits else 0) << n)
    while a.bit_length() >= g.bit_length():
        a ^= g << (a.bit_length() - g.bit_length())
    return _rev(a, n) ^ ((1 << n) - 1)


def ref_frame_ok(raw):
    """True if ``raw`` carries correct check bytes for its protocol."""
    if raw[0] >= 0xF0:   # CRC: address + 112
        c = _ref_crc(raw[4:-2], 14, 0x22F0)
        return raw[3] == _ref_crc(raw[:3], 7, 0x76) and raw[-2] == c & 0x7F and \
            raw[-1] == c >> 7
    if len(raw) == 4:
        return raw[3] == sum(raw[:3]) & 0x7F
    return raw[3] == sum(raw[:3]) & 0x7F and raw[-1] == sum(raw[4:-1]) & 0x7F


addresses = st.integers(128, 135)
our_addresses = st.sampled_from([128, 129])
channels = st.sampled_from([1, 2])


@st.composite
def any_packet(draw, addr=addresses):
    """A valid encoded packet of any supported kind, with its expected decoded fields."""
    a = draw(addr)
    kind = draw(st.sampled_from(['set', 'get', 'reply', 'legacy']))
    crc = draw(st.booleans())
    if kind == 'legacy':
        cmd, d = draw(st.integers(0, 17)), draw(st.integers(0, 127))
        return p.encode_legacy(a, cmd, d), ('legacy', a, False, cmd, d)
    target = draw(st.sampled_from([ord('M'), ord('P'), ord('Q'), ord('R')]))
    number = draw(st.sampled_from([1, 2, ord('*')]))
    if kind == 'set':
        t = draw(st.sampled_from(p.SET_TYPES))
        v = draw(st.integers(-p.MAX_VALUE, p.MAX_VALUE))
        return p.encode_set(a, t, target, number, v, crc), ('set', a, crc, t, v, target, number)
    unscaled = draw(st.booleans())
    t = draw(st.sampled_from(p.GET_TYPES))
    if kind == 'get':
        return (p.encode_get(a, t, target, number, crc, unscaled),
                ('get', a, crc, t, target, number, unscaled))
    v = draw(st.integers(-p.MAX_VALUE, p.MAX_VALUE))
    return (p.encode_reply(a, t, target, number, v, crc, unscaled),
            ('reply', a, crc, t, v, target, number, unscaled))


def fields(pkt):
    if pkt.kind == 'legacy':
        return ('legacy', pkt.address, pkt.crc, pkt.command, pkt.data)
    if pkt.kind == 'set':
        return ('set', pkt.address, pkt.crc, pkt.subtype, pkt.value, pkt.target, pkt.number)
    if pkt.kind == 'get':
        return ('get', pkt.address, pkt.crc, pkt.subtype, pkt.target, pkt.number, pkt.unscaled)
    return ('reply', pkt.address, pkt.crc, pkt.subtype, pkt.value, pkt.target, pkt.number,
            pkt.unscaled)


@FAST
@given(st.binary(max_size=400))
def test_arbitrary_bytes_never_raise_and_never_act_on_bad_packets(data):
    emu = VirtualSabertooth(addresses=(128, 129), describe_timeout_s=0.1)
    emu.feed(data, 0.0)
    emu.tick(1.0)
    for _t, pkt in emu.packets:
        assert ref_frame_ok(pkt.raw)
        assert data[pkt.offset:pkt.offset + len(pkt.raw)] == pkt.raw


@FAST
@given(st.lists(st.one_of(st.binary(max_size=12), any_packet().map(lambda x: x[0])),
                max_size=30))
def test_mixed_streams_only_valid_packets_are_acted_on(chunks):
    data = b''.join(chunks)
    emu = VirtualSabertooth(addresses=tuple(range(128, 136)))
    emu.feed(data, 0.0)
    for _t, pkt in emu.packets:
        assert ref_frame_ok(pkt.raw)
        assert data[pkt.offset:pkt.offset + len(pkt.raw)] == pkt.raw


@FAST
@given(st.binary(max_size=64), any_packet(our_addresses), st.binary(max_size=64))
def test_resynchronises_at_next_valid_packet(garbage, packet, trailer):
    raw, expected = packet
    dec = p.PacketDecoder()
    got = dec.feed(garbage + raw + trailer)
    assert any(x.offset == len(garbage) and fields(x) == expected for x in got)


@FAST
@given(any_packet(), st.data())
def test_single_bit_error_is_never_acted_on(packet, data):
    raw, _ = packet
    i = data.draw(st.integers(0, len(raw) - 1))
    bit = data.draw(st.integers(0, 7))
    bad = bytearray(raw)
    bad[i] ^= 1 << bit
    assert p.PacketDecoder().feed(bytes(bad)) == []


@FAST
@given(any_packet())
def test_encode_then_decode_is_identity(packet):
    raw, expected = packet
    got = p.PacketDecoder().feed(raw)
    assert len(got) == 1 and fields(got[0]) == expected and got[0].raw == raw


@FAST
@given(our_addresses, channels, st.integers(-p.FULL_SCALE, p.FULL_SCALE), st.booleans())
def test_motor_command_roundtrip_through_emulator(addr, ch, value, crc):
    emu = VirtualSabertooth()
    emu.feed(p.encode_motor(addr, ch, value, crc), 0.0)
    assert emu.output_value(addr, ch) == value
    assert emu.output_value(addr, 3 - ch) == 0


@FAST
@given(our_addresses, channels, st.integers(-127, 127))
def test_legacy_motor_roundtrip_through_emulator(addr, ch, value):
    emu = VirtualSabertooth()
    emu.feed(p.encode_legacy_motor(addr, ch, value), 0.0)
    assert emu.output_value(addr, ch) == round(value / 127 * p.FULL_SCALE)


@FAST
@given(our_addresses, st.sampled_from([p.GET_BATTERY, p.GET_CURRENT, p.GET_TEMPERATURE]),
       channels, st.booleans(), st.floats(6.0, 33.6))
def test_get_is_answered_with_matching_reply(addr, kind, ch, crc, battery_v):
    emu = VirtualSabertooth(battery_v=battery_v)
    reply = emu.feed(p.encode_get(addr, kind, p.TYPE_MOTOR, ch, crc), 0.0)
    (r,) = p.PacketDecoder().feed(reply)
    assert (r.kind, r.address, r.crc, r.subtype, r.number) == ('reply', addr, crc, kind, ch)
    if kind == p.GET_BATTERY:
        assert r.value == round(battery_v * 10)
