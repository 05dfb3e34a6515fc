"""Virtual Sabertooth 2x32: a serial-level emulator of one or two drivers on one line.

Core (:class:`VirtualSabertooth`, no I/O, time injected in seconds):

* accepts every supported protocol on the same line, as the real driver does: new packet
  serial with CRC (address | 0xF0), new packet serial with checksum, and legacy 4-byte
  packets; it checks the CRC/checksum and ignores bad packets, resynchronising on the next
  address byte (>= 128) via :class:`~testbed_drivers.sabertooth.protocol.PacketDecoder`;
* per channel duty value (-2047..2047) and output voltage ``value / 2047 * V_ref`` with
  ``V_ref`` the battery voltage or, if configured, the fixed compensation voltage (volts);
* serial timeout: Set TIMEOUT (ms; 0 = DEScribe setting, -1 = none) or legacy command 14
  (100 ms units, 0 = off); when no valid command reaches an address within the timeout, its
  channels stop (value 0); a pulled cable (:meth:`VirtualSabertooth.line_lost`) always stops
  them; the next valid command to a channel restarts it;
* answers Get battery (0.1 V), current (0.1 A), temperature (degC) and value when
  ``replies`` is True (S2 wired);
* fault injection: ``corrupt_probability`` flips one random bit in that fraction of the
  received bytes.

The pty wrapper :class:`VirtualSabertoothPty` runs the core in a thread on a pseudo-terminal
(:class:`~testbed_drivers.emulators.pty_port.PtyPort`). Getting the applied voltages out (for
a simulated plant): :meth:`VirtualSabertoothPty.voltages` returns ``{(address, channel):
volts}``, :meth:`VirtualSabertoothPty.wheel_voltages` returns a list in wheel order for a
wiring map, and ``on_change(address, channel, value, volts, source)`` is called on every
change of an output. Console script: ``virtual_sabertooth`` (see :func:`main`).
"""
import argparse
from collections import deque
import random
import signal
import sys
import threading
import time

from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.sabertooth import protocol as p

CHANNELS = (1, 2)


class VirtualSabertooth:
    """Emulator core for the drivers at ``addresses`` (at most two on this testbed line).

    Args:
        addresses: packet-serial addresses answered (128..135).
        battery_v: battery (input) voltage in volts.
        describe_timeout_s: DEScribe Serial Timeout in seconds (None = Infinity).
        compensation_v: fixed battery compensation voltage in volts (None = off).
        temperature_c: reported temperature in degC.
        full_scale_current_a: reported current at full duty in amperes.
        replies: answer Get requests (S2 connected).
        corrupt_probability: fraction of received bytes that get one random bit flipped.
        seed: random seed for the corruption.

    """

    def __init__(self, addresses=(128, 129), battery_v=24.0, describe_timeout_s=None,
                 compensation_v=None, temperature_c=30.0, full_scale_current_a=10.0,
                 replies=True, corrupt_probability=0.0, seed=0, on_change=None):
        addresses = tuple(addresses)
        if not 1 <= len(addresses) <= 8 or len(set(addresses)) != len(addresses):
            raise ValueError(f'addresses: need 1..8 distinct addresses, got {addresses!r}')
        for a in addresses:
            if not p.ADDRESS_MIN <= a <= p.ADDRESS_MAX:
                raise ValueError(f'addresses: {a!r} outside {p.ADDRESS_MIN}..{p.ADDRESS_MAX}')
        self.addresses = addresses
        self.battery_v = float(battery_v)
        self.describe_timeout_s = describe_timeout_s
        self.compensation_v = compensation_v
        self.temperature_c = float(temperature_c)
        self.full_scale_current_a = float(full_scale_current_a)
        self.replies = replies
        self.corrupt_probability = float(corrupt_probability)
        self.on_change = on_change
        self._rng = random.Random(seed)
        self.decoder = p.PacketDecoder()
        self.values = {(a, c): 0 for a in addresses for c in CHANNELS}
        self.shutdown = {(a, c): False for a in addresses for c in CHANNELS}
        self.timeout_s = {a: describe_timeout_s for a in addresses}
        self.last_valid = {a: None for a in addresses}
        self.timed_out = {a: False for a in addresses}
        self.events = deque(maxlen=20000)   # (time, address, channel, value, source)
        self.packets = deque(maxlen=20000)  # (time, Packet) acted upon
        self.acted = 0
        self.motor_commands = 0   # Set VALUE / legacy drive packets acted upon
        self.other_address = 0
        self.corrupted_bytes = 0

    # -- input --------------------------------------------------------------------
    def feed(self, data, now):
        """Process received bytes at time ``now`` (s); return the reply bytes to send."""
        data = bytes(data)
        if self.corrupt_probability > 0.0 and data:
            buf = bytearray(data)
            for i in range(len(buf)):
                if self._rng.random() < self.corrupt_probability:
                    buf[i] ^= 1 << self._rng.randrange(8)
                    self.corrupted_bytes += 1
            data = bytes(buf)
        self.tick(now)
        out = bytearray()
        for pkt in self.decoder.feed(data):
            out += self._act(pkt, now)
        return bytes(out)

    def _set_value(self, key, value, now, source):
        if self.values[key] != value:
            self.values[key] = value
            if self.on_change is not None:
                self.on_change(key[0], key[1], self.output_value(*key), self.voltage(*key),
                               source)
        self.events.append((now, key[0], key[1], value, source))

    def _channels(self, addr, number):
        if number in (1, ord('1')):
            return [(addr, 1)]
        if number in (2, ord('2')):
            return [(addr, 2)]
        if number == p.NUMBER_ALL:
            return [(addr, 1), (addr, 2)]
        return []

    def _act(self, pkt, now):
        if pkt.address not in self.addresses:
            self.other_address += 1
            return b''
        addr = pkt.address
        if pkt.kind == 'reply':
            return b''
        if pkt.kind == 'get':
            self.acted += 1
            self.packets.append((now, pkt))
            return self._reply(pkt)
        self.acted += 1
        self.packets.append((now, pkt))
        self.last_valid[addr] = now
        self.timed_out[addr] = False
        if pkt.kind == 'legacy':
            self._act_legacy(pkt, now)
            return b''
        # Set
        if pkt.target != p.TYPE_MOTOR:
            return b''
        if pkt.subtype == p.SET_VALUE:
            self.motor_commands += 1
            v = max(-p.FULL_SCALE, min(p.FULL_SCALE, pkt.value))
            for key in self._channels(addr, pkt.number):
                self._set_value(key, v, now, 'command')
        elif pkt.subtype == p.SET_SHUTDOWN:
            for key in self._channels(addr, pkt.number):
                self.shutdown[key] = pkt.value != 0
                self.events.append((now, key[0], key[1], self.output_value(*key), 'shutdown'))
        elif pkt.subtype == p.SET_TIMEOUT:
            if pkt.value < 0:
                self.timeout_s[addr] = None
            elif pkt.value == 0:
                self.timeout_s[addr] = self.describe_timeout_s
            else:
                self.timeout_s[addr] = pkt.value / 1000.0
        return b''  # KEEPALIVE: only the timer restart above

    def _act_legacy(self, pkt, now):
        addr, cmd, d = pkt.address, pkt.command, pkt.data
        if cmd in (p.LEGACY_M1_FORWARD, p.LEGACY_M1_BACKWARD, p.LEGACY_M2_FORWARD,
                   p.LEGACY_M2_BACKWARD):
            self.motor_commands += 1
            ch = 1 if cmd < 4 else 2
            sign = -1 if cmd in (p.LEGACY_M1_BACKWARD, p.LEGACY_M2_BACKWARD) else 1
            self._set_value((addr, ch), sign * int(round(d / 127 * p.FULL_SCALE)), now,
                            'command')
        elif cmd in (p.LEGACY_M1_7BIT, p.LEGACY_M2_7BIT):
            self.motor_commands += 1
            ch = 1 if cmd == p.LEGACY_M1_7BIT else 2
            v = max(-p.FULL_SCALE, min(p.FULL_SCALE, int(round((d - 64) / 64 * p.FULL_SCALE))))
            self._set_value((addr, ch), v, now, 'command')
        elif cmd == p.LEGACY_SERIAL_TIMEOUT:
            self.timeout_s[addr] = None if d == 0 else d * p.LEGACY_TIMEOUT_UNIT_S
        # Other legacy commands (min/max voltage, baud, ramping, deadband, mixed) are accepted
        # and ignored by the emulator.

    def _reply(self, pkt):
        if not self.replies or pkt.target != p.TYPE_MOTOR:
            return b''
        if pkt.subtype == p.GET_BATTERY:
            value = int(round(self.battery_v * 10))
        elif pkt.subtype == p.GET_CURRENT:
            ch = pkt.number if pkt.number in CHANNELS else 1
            value = int(round(self.current_a(pkt.address, ch) * 10))
        elif pkt.subtype == p.GET_TEMPERATURE:
            value = int(round(self.temperature_c))
        else:
            ch = pkt.number if pkt.number in CHANNELS else 1
            value = self.output_value(pkt.address, ch)
        return p.encode_reply(pkt.address, pkt.subtype, pkt.target, pkt.number, value,
                              pkt.crc, pkt.unscaled)

    # -- time -----------------------------------------------------------------------
    def tick(self, now):
        """Apply the serial timeout at time ``now`` (s)."""
        for addr in self.addresses:
            t = self.timeout_s[addr]
            last = self.last_valid[addr]
            if t is None or t <= 0 or last is None or self.timed_out[addr]:
                continue
            if now - last > t:
                self._timeout(addr, last + t)

    def _timeout(self, addr, when):
        self.timed_out[addr] = True
        for c in CHANNELS:
            self._set_value((addr, c), 0, when, 'timeout')

    def line_lost(self, now):
        """Physical line disconnection: always a serial timeout (all channels stop)."""
        for addr in self.addresses:
            if not self.timed_out[addr]:
                self._timeout(addr, now)

    # -- outputs ----------------------------------------------------------------------
    def output_value(self, address, channel):
        """Applied duty value -2047..2047 (0 while shut down)."""
        key = (address, channel)
        return 0 if self.shutdown[key] else self.values[key]

    def reference_v(self):
        """Full-scale output voltage in volts (compensation voltage or battery)."""
        return self.compensation_v if self.compensation_v else self.battery_v

    def voltage(self, address, channel):
        """Mean output voltage of a channel in volts."""
        return self.output_value(address, channel) / p.FULL_SCALE * self.reference_v()

    def current_a(self, address, channel):
        """Modelled motor current in amperes (proportional to duty)."""
        return self.output_value(address, channel) / p.FULL_SCALE * self.full_scale_current_a

    def voltages(self):
        """Return ``{(address, channel): volts}`` for every emulated channel."""
        return {key: self.voltage(*key) for key in self.values}


class VirtualSabertoothPty:
    """Runs a :class:`VirtualSabertooth` on a pseudo-terminal in a background thread.

    Args:
        sabertooth: the emulator core (a default two-address core if None).
        link_path: stable symlink to the slave device (recommended; survives pull/restore).
        baud: if given, consume bytes no faster than the serial line would (10 bits/byte).
        tick_s: timeout resolution of the emulator loop in seconds.

    Thread safety: public methods take an internal lock.
    """

    def __init__(self, sabertooth=None, link_path=None, baud=None, tick_s=0.002):
        self.core = sabertooth or VirtualSabertooth()
        self.pty = PtyPort(link_path)
        self.baud = baud
        self.tick_s = tick_s
        self.lock = threading.RLock()
        self._stop = threading.Event()
        self._thread = None
        self.bytes_received = 0
        self.clock = time.monotonic

    @property
    def path(self):
        """Device path for the driver (symlink or /dev/pts/N)."""
        return self.pty.path

    @property
    def slave_path(self):
        """The current /dev/pts/N slave name."""
        return self.pty.slave_path

    def start(self):
        """Start the emulator thread; returns self."""
        self._thread = threading.Thread(target=self._run, name='virtual_sabertooth',
                                        daemon=True)
        self._thread.start()
        return self

    def stop(self):
        """Stop the thread and close the pty."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        with self.lock:
            self.pty.close()

    def _run(self):
        budget_t = self.clock()
        while not self._stop.is_set():
            with self.lock:
                is_open = self.pty.is_open
            if not is_open:
                with self.lock:
                    self.core.tick(self.clock())
                time.sleep(self.tick_s)
                continue
            self.pty.wait_readable(self.tick_s)
            with self.lock:
                chunk = 64 if self.baud else 4096
                data = self.pty.read(chunk)
                now = self.clock()
                if data:
                    self.bytes_received += len(data)
                    reply = self.core.feed(data, now)
                    if reply:
                        self.pty.write(reply)
                else:
                    self.core.tick(now)
            if data and self.baud:
                budget_t = max(budget_t, now - 0.01) + len(data) * 10.0 / self.baud
                delay = budget_t - self.clock()
                if delay > 0:
                    time.sleep(delay)

    # -- fault injection --------------------------------------------------------------
    def pull_cable(self):
        """Disconnect: close the pty and remove the symlink; the motors stop (timeout)."""
        with self.lock:
            self.pty.close()
            self.core.line_lost(self.clock())

    def restore_cable(self):
        """Plug a fresh pty in under the same symlink."""
        with self.lock:
            self.pty.open()

    def set_corruption(self, probability):
        """Flip one random bit in this fraction (0..1) of the received bytes."""
        with self.lock:
            self.core.corrupt_probability = float(probability)

    # -- outputs ----------------------------------------------------------------------
    def voltages(self):
        """Return ``{(address, channel): volts}`` (mean applied output voltages)."""
        with self.lock:
            return self.core.voltages()

    def values(self):
        """Return ``{(address, channel): duty value}`` (-2047..2047)."""
        with self.lock:
            return {k: self.core.output_value(*k) for k in self.core.values}

    def wheel_voltages(self, wiring):
        """Voltages in wheel order for ``wiring`` = [(address, channel, polarity), ...]."""
        with self.lock:
            return [pol * self.core.voltage(a, c) for a, c, pol in wiring]

    def events(self):
        """Copy of the output event log: (time s, address, channel, value, source)."""
        with self.lock:
            return list(self.core.events)

    def packets(self):
        """Copy of the log of packets acted upon: (time s, Packet)."""
        with self.lock:
            return list(self.core.packets)


def main(argv=None):
    """Console script ``virtual_sabertooth``: run the emulator on a pty, print the path."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--link', default=None,
                    help='create this symlink to the slave pty (e.g. /tmp/testbed_sabertooth)')
    ap.add_argument('--addresses', type=int, nargs='+', default=[128, 129])
    ap.add_argument('--battery-v', type=float, default=24.0, help='battery voltage, V')
    ap.add_argument('--compensation-v', type=float, default=None,
                    help='fixed battery compensation voltage, V (default: off)')
    ap.add_argument('--describe-timeout-s', type=float, default=None,
                    help='DEScribe serial timeout, s (default: Infinity)')
    ap.add_argument('--no-replies', action='store_true', help='S2 not wired: no Get replies')
    ap.add_argument('--baud', type=int, default=None,
                    help='pace reception at this baud rate (default: unpaced)')
    ap.add_argument('--corrupt', type=float, default=0.0,
                    help='fraction of received bytes with one bit flipped')
    ap.add_argument('--print-period-s', type=float, default=0.0,
                    help='print channel voltages with this period, s (0 = never)')
    args = ap.parse_args(argv)
    try:
        core = VirtualSabertooth(args.addresses, args.battery_v, args.describe_timeout_s,
                                 args.compensation_v, replies=not args.no_replies,
                                 corrupt_probability=args.corrupt)
    except ValueError as exc:
        print(f'virtual_sabertooth: {exc}', file=sys.stderr)
        return 2
    emu = VirtualSabertoothPty(core, link_path=args.link, baud=args.baud).start()
    print(f'slave: {emu.slave_path}', flush=True)
    if args.link:
        print(f'link: {args.link}', flush=True)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    try:
        while not done.wait(args.print_period_s or 0.5):
            if args.print_period_s:
                v = emu.voltages()
                print(' '.join(f'{a}/M{c}: {x:+7.3f} V' for (a, c), x in sorted(v.items())),
                      flush=True)
    finally:
        emu.stop()
    return 0


if __name__ == '__main__':
    sys.exit(main())
