"""Sabertooth 2x32 packet serial protocols: encoders and a resynchronising stream decoder.

Pure Python, no I/O, no rclpy. Two protocols (Dimension Engineering: the Sabertooth 2x32
manual's packetized serial, and the USB Sabertooth packet serial reference):

New ("USB Sabertooth") packet serial, Set (command 40) / Get (command 41), reply 73::

    byte0  address (128..135), OR 0xF0 (= +112) when CRC protected
    byte1  command
    byte2  data[0] (flags: set/get type, bit 0 = sign of the value)
    byte3  check 1: crc7(byte0..2)  or  sum(byte0..2) & 0x7F
    byte4  data[1..n-1]
    tail   CRC:      crc14(data[1..n-1]) as two 7-bit bytes, low first
           checksum: sum(data[1..n-1]) & 0x7F (one byte)

  Set data = [set_type | sign, |v| & 0x7F, (|v| >> 7) & 0x7F, type, number] (10 bytes with CRC,
  9 with checksum); Get data = [get_type | (unscaled ? 2 : 0), type, number] (8 / 7 bytes);
  reply = [addr, 73, get_type | sign, check1, v_lo7, v_hi7, type, number, check2] (10 / 9 bytes).

Legacy packet serial: ``[address, command, data, (address + command + data) & 0x7F]``.

Framing rule used by the decoder (as on the real driver): an address byte is >= 128 and every
other byte is <= 127, so any byte >= 128 starts a new packet and the decoder resynchronises on
it; packets with a bad checksum/CRC are dropped and counted, never acted upon.
"""
from collections import deque
from dataclasses import dataclass
import math

from testbed_drivers.sabertooth.crc import checksum7, crc14, crc7

ADDRESS_MIN = 128
ADDRESS_MAX = 135
CRC_ADDRESS_FLAG = 0x70  # 128 | 0x70 == 128 | 0xF0 == 240 (= address + 112)

CMD_SET = 40
CMD_GET = 41
CMD_REPLY = 73

SET_VALUE = 0x00
SET_KEEPALIVE = 0x10
SET_SHUTDOWN = 0x20
SET_TIMEOUT = 0x40
SET_TYPES = (SET_VALUE, SET_KEEPALIVE, SET_SHUTDOWN, SET_TIMEOUT)

GET_VALUE = 0x00
GET_BATTERY = 0x10
GET_CURRENT = 0x20
GET_TEMPERATURE = 0x40
GET_TYPES = (GET_VALUE, GET_BATTERY, GET_CURRENT, GET_TEMPERATURE)
GET_UNSCALED_FLAG = 0x02

TYPE_MOTOR = ord('M')
NUMBER_ALL = ord('*')

MAX_VALUE = 16383          # 14-bit magnitude carried by Set / reply
FULL_SCALE = 2047          # meaningful motor range: -2047 full reverse .. +2047 full forward
SHUTDOWN_ON_VALUE = 2048   # DE library: shutDown(on) sends 2048, off sends 0
INFINITE_TIMEOUT_MS = -1   # Set TIMEOUT: -1 disables the serial timeout, 0 = DEScribe setting

# Legacy commands (the 2x32 manual's packetized serial)
LEGACY_M1_FORWARD = 0
LEGACY_M1_BACKWARD = 1
LEGACY_MIN_VOLTAGE = 2
LEGACY_MAX_VOLTAGE = 3
LEGACY_M2_FORWARD = 4
LEGACY_M2_BACKWARD = 5
LEGACY_M1_7BIT = 6
LEGACY_M2_7BIT = 7
LEGACY_SERIAL_TIMEOUT = 14
LEGACY_BAUD = 15
LEGACY_RAMPING = 16
LEGACY_DEADBAND = 17
LEGACY_COMMANDS = range(0, 18)
LEGACY_MAX_DATA = 127
LEGACY_TIMEOUT_UNIT_S = 0.1

# Frame sizes in bytes
LEGACY_LENGTH = 4
SET_LENGTH = {True: 10, False: 9}
GET_LENGTH = {True: 8, False: 7}
REPLY_LENGTH = {True: 10, False: 9}


def _check_address(address):
    if not isinstance(address, int) or not ADDRESS_MIN <= address <= ADDRESS_MAX:
        raise ValueError(f'address must be an integer in {ADDRESS_MIN}..{ADDRESS_MAX}, '
                         f'got {address!r}')


def _check_7bit(name, value):
    if not isinstance(value, int) or not 0 <= value <= 127:
        raise ValueError(f'{name} must be an integer in 0..127, got {value!r}')


def encode_packet(address, command, data, crc=True):
    """Frame a new-protocol packet (Set/Get/reply) exactly as DE's CommandWriter does.

    ``data`` is the list of 7-bit data bytes (``data[0]`` is the flags byte).
    """
    _check_address(address)
    _check_7bit('command', command)
    if not data:
        raise ValueError('data must hold at least the flags byte')
    for i, b in enumerate(data):
        _check_7bit(f'data[{i}]', b)
    head = [address | 0xF0 if crc else address, command, data[0]]
    out = head + [crc7(head) if crc else checksum7(head)]
    rest = list(data[1:])
    if rest:
        out += rest
        if crc:
            c = crc14(rest)
            out += [c & 0x7F, (c >> 7) & 0x7F]
        else:
            out.append(checksum7(rest))
    return bytes(out)


def _split_value(value):
    value = int(value)
    mag = min(abs(value), MAX_VALUE)
    return (1 if value < 0 else 0), mag & 0x7F, (mag >> 7) & 0x7F


def encode_set(address, set_type, target, number, value, crc=True):
    """Encode a Set packet; ``value`` is clamped to +-16383 like the DE library."""
    if set_type not in SET_TYPES:
        raise ValueError(f'set_type must be one of {SET_TYPES}, got {set_type!r}')
    sign, lo, hi = _split_value(value)
    return encode_packet(address, CMD_SET, [set_type | sign, lo, hi, target, number], crc)


def encode_motor(address, channel, value, crc=True):
    """Encode 'Set motor ``channel`` (1 or 2) to duty ``value``' (-2047..2047 = -100..100 %)."""
    if channel not in (1, 2):
        raise ValueError(f'channel must be 1 or 2, got {channel!r}')
    return encode_set(address, SET_VALUE, TYPE_MOTOR, channel, value, crc)


def encode_keepalive(address, crc=True):
    """Encode a keep-alive (Set KEEPALIVE on all motors) that restarts the serial timeout."""
    return encode_set(address, SET_KEEPALIVE, TYPE_MOTOR, NUMBER_ALL, 0, crc)


def encode_shutdown(address, channel, on, crc=True):
    """Encode Set SHUTDOWN for motor ``channel`` (on: 2048, off: 0, as the DE library)."""
    return encode_set(address, SET_SHUTDOWN, TYPE_MOTOR, channel,
                      SHUTDOWN_ON_VALUE if on else 0, crc)


def timeout_ms(timeout_s):
    """Convert a serial timeout in seconds to the Set TIMEOUT value in milliseconds.

    ``None`` or ``inf`` disable the timeout (-1); 0 selects the DEScribe setting; otherwise the
    value is rounded to the nearest millisecond and limited to 1..16383 ms.
    """
    if timeout_s is None or math.isinf(timeout_s):
        return INFINITE_TIMEOUT_MS
    if timeout_s < 0 or math.isnan(timeout_s):
        raise ValueError(f'timeout must be >= 0 s, got {timeout_s!r}')
    if timeout_s == 0:
        return 0
    return max(1, min(MAX_VALUE, int(round(timeout_s * 1000.0))))


def encode_set_timeout(address, timeout_s, crc=True):
    """Encode Set TIMEOUT (serial timeout, milliseconds) for all motors of ``address``."""
    return encode_set(address, SET_TIMEOUT, TYPE_MOTOR, NUMBER_ALL, timeout_ms(timeout_s), crc)


def encode_get(address, get_type, target=TYPE_MOTOR, number=1, crc=True, unscaled=False):
    """Encode a Get request (battery 0x10, current 0x20, temperature 0x40, value 0x00)."""
    if get_type not in GET_TYPES:
        raise ValueError(f'get_type must be one of {GET_TYPES}, got {get_type!r}')
    flags = get_type | (GET_UNSCALED_FLAG if unscaled else 0)
    return encode_packet(address, CMD_GET, [flags, target, number], crc)


def encode_reply(address, get_type, target, number, value, crc=True, unscaled=False):
    """Encode a Get reply (command 73) as the driver sends it back (used by the emulator)."""
    sign, lo, hi = _split_value(value)
    flags = get_type | (GET_UNSCALED_FLAG if unscaled else 0) | sign
    return encode_packet(address, CMD_REPLY, [flags, lo, hi, target, number], crc)


def encode_legacy(address, command, data):
    """Encode a legacy 4-byte packet ``[address, command, data, checksum]``."""
    _check_address(address)
    if command not in LEGACY_COMMANDS:
        raise ValueError(f'legacy command must be in 0..17, got {command!r}')
    _check_7bit('data', data)
    return bytes([address, command, data, checksum7((address, command, data))])


def encode_legacy_motor(address, channel, value):
    """Encode legacy drive ``channel`` at ``value`` -127..127 (commands 0/1 and 4/5)."""
    if channel not in (1, 2):
        raise ValueError(f'channel must be 1 or 2, got {channel!r}')
    value = max(-LEGACY_MAX_DATA, min(LEGACY_MAX_DATA, int(value)))
    command = (0 if channel == 1 else 4) + (1 if value < 0 else 0)
    return encode_legacy(address, command, abs(value))


def encode_legacy_motor_7bit(address, channel, value):
    """Encode legacy 7-bit drive (commands 6/7): data = 64 + value, value -64..63, 64 = stop."""
    if channel not in (1, 2):
        raise ValueError(f'channel must be 1 or 2, got {channel!r}')
    data = max(0, min(127, 64 + int(value)))
    return encode_legacy(address, LEGACY_M1_7BIT if channel == 1 else LEGACY_M2_7BIT, data)


def legacy_timeout_units(timeout_s):
    """Return the legacy command-14 data (100 ms units, rounded up, 0 = off, max 127)."""
    if timeout_s is None or math.isinf(timeout_s) or timeout_s == 0:
        return 0
    if timeout_s < 0 or math.isnan(timeout_s):
        raise ValueError(f'timeout must be >= 0 s, got {timeout_s!r}')
    return max(1, min(127, math.ceil(round(timeout_s / LEGACY_TIMEOUT_UNIT_S, 9))))


def encode_legacy_timeout(address, timeout_s):
    """Encode legacy command 14 (serial timeout in 100 ms units, rounded up)."""
    return encode_legacy(address, LEGACY_SERIAL_TIMEOUT, legacy_timeout_units(timeout_s))


@dataclass(frozen=True)
class Packet:
    """One decoded, check-verified packet.

    ``kind`` is 'legacy', 'set', 'get' or 'reply'; ``address`` is 128..135 (CRC flag removed);
    ``subtype`` is the set/get type (sign and unscaled bits removed); ``value`` is signed.
    For legacy packets ``command``/``data`` carry the raw command and data bytes.
    """

    kind: str
    address: int
    crc: bool
    command: int
    data: int = 0
    subtype: int = 0
    value: int = 0
    target: int = 0
    number: int = 0
    unscaled: bool = False
    raw: bytes = b''
    offset: int = 0


def _expected_length(address_byte, command):
    """Return the frame length for this address byte + command, or None if invalid."""
    crc = (address_byte & CRC_ADDRESS_FLAG) == CRC_ADDRESS_FLAG
    if command == CMD_SET:
        return SET_LENGTH[crc]
    if command == CMD_GET:
        return GET_LENGTH[crc]
    if command == CMD_REPLY:
        return REPLY_LENGTH[crc]
    if command in LEGACY_COMMANDS and not crc:
        return LEGACY_LENGTH
    return None


def _valid_address_byte(b):
    return ADDRESS_MIN <= b <= ADDRESS_MAX or (ADDRESS_MIN | 0x70) <= b <= (ADDRESS_MAX | 0x70)


def verify_frame(frame):
    """Return an error string if ``frame`` (one complete packet) fails its checks, else ''."""
    n = len(frame)
    crc = (frame[0] & CRC_ADDRESS_FLAG) == CRC_ADDRESS_FLAG
    if crc:
        if crc7(frame[0:3]) != frame[3]:
            return 'bad CRC-7'
        c = crc14(frame[4:n - 2])
        if (c & 0x7F) != frame[n - 2] or ((c >> 7) & 0x7F) != frame[n - 1]:
            return 'bad CRC-14'
        return ''
    if checksum7(frame[0:3]) != frame[3]:
        return 'bad checksum'
    if n > 4 and checksum7(frame[4:n - 1]) != frame[n - 1]:
        return 'bad data checksum'
    return ''


def parse_frame(frame, offset=0):
    """Parse one complete, verified frame into a :class:`Packet`."""
    frame = bytes(frame)
    crc = (frame[0] & CRC_ADDRESS_FLAG) == CRC_ADDRESS_FLAG
    address = frame[0] & ~CRC_ADDRESS_FLAG & 0xFF
    command = frame[1]
    if command == CMD_SET or command == CMD_REPLY:
        flags = frame[2]
        mag = frame[4] | (frame[5] << 7)
        value = -mag if flags & 1 else mag
        kind = 'set' if command == CMD_SET else 'reply'
        subtype = flags & ~0x01 & ~GET_UNSCALED_FLAG if kind == 'reply' else flags & ~0x01
        return Packet(kind, address, crc, command, subtype=subtype, value=value,
                      target=frame[6], number=frame[7],
                      unscaled=bool(kind == 'reply' and flags & GET_UNSCALED_FLAG),
                      raw=frame, offset=offset)
    if command == CMD_GET:
        flags = frame[2]
        return Packet('get', address, crc, command, subtype=flags & ~0x03,
                      target=frame[4], number=frame[5],
                      unscaled=bool(flags & GET_UNSCALED_FLAG), raw=frame, offset=offset)
    return Packet('legacy', address, False, command, data=frame[2], raw=frame, offset=offset)


class PacketDecoder:
    """Byte-stream decoder for every supported protocol; never raises on any input.

    Feed arbitrary bytes with :meth:`feed`; it returns the packets that passed their checks.
    Counters: ``packets`` (good), ``bad_check`` (checksum/CRC failures), ``discarded_bytes``
    (bytes skipped while resynchronising). ``errors`` keeps the last few error descriptions,
    each naming the stream byte offset of the rejected packet.
    """

    def __init__(self, kinds=None, max_errors=16):
        """Create a decoder; ``kinds`` optionally restricts the accepted packet kinds."""
        self.kinds = None if kinds is None else frozenset(kinds)
        self.packets = 0
        self.bad_check = 0
        self.discarded_bytes = 0
        self.errors = deque(maxlen=max_errors)
        self._buf = bytearray()
        self._start = 0      # stream offset of _buf[0]
        self._offset = 0     # stream offset of the next byte
        self._need = None

    def reset(self):
        """Drop any partial packet (e.g. after the port was reopened)."""
        self.discarded_bytes += len(self._buf)
        self._buf.clear()
        self._need = None

    def _error(self, text):
        self.errors.append(f'{text} in packet at byte offset {self._start}')

    def feed(self, data):
        """Consume ``data`` (bytes-like) and return the list of valid :class:`Packet` s."""
        out = []
        for b in bytes(data):
            offset = self._offset
            self._offset += 1
            if b >= 0x80:
                if self._buf:
                    self.discarded_bytes += len(self._buf)
                    self._error('truncated packet (new address byte)')
                self._buf.clear()
                self._need = None
                if _valid_address_byte(b):
                    self._buf.append(b)
                    self._start = offset
                else:
                    self.discarded_bytes += 1
                continue
            if not self._buf:
                self.discarded_bytes += 1
                continue
            self._buf.append(b)
            if len(self._buf) == 2:
                self._need = _expected_length(self._buf[0], b)
                if self._need is None:
                    self._error(f'unknown command {b}')
                    self.discarded_bytes += len(self._buf)
                    self._buf.clear()
                continue
            if len(self._buf) == self._need:
                frame = bytes(self._buf)
                self._buf.clear()
                self._need = None
                err = verify_frame(frame)
                if err:
                    self.bad_check += 1
                    self._error(err)
                    continue
                pkt = parse_frame(frame, self._start)
                if self.kinds is not None and pkt.kind not in self.kinds:
                    continue
                self.packets += 1
                out.append(pkt)
        return out
