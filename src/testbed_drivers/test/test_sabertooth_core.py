"""Driver core tests without ROS: mapping, safety gate, reconnect, serial transport."""
import math
import os
import time

import pytest
import serial

from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.emulators.virtual_sabertooth import VirtualSabertooth
from testbed_drivers.sabertooth import protocol as p
from testbed_drivers.sabertooth.bus import (CommandGate, SabertoothBus, SabertoothDriverCore,
                                            volts_to_value)
from testbed_drivers.sabertooth.config import SabertoothConfig
from testbed_drivers.serial_port import SerialPort


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class EmulatorPort:
    """SerialPort look-alike wired straight to an in-memory VirtualSabertooth."""

    def __init__(self, emu, clock):
        self.emu, self.clock = emu, clock
        self.plugged = True
        self._open = False
        self.open_count = 0
        self.io_errors = 0
        self.open_failures = 0
        self.last_error = ''
        self._rx = b''

    @property
    def is_open(self):
        return self._open

    def ensure_open(self, now=None):
        if not self._open and self.plugged:
            self._open = True
            self.open_count += 1
            self.last_error = ''
        elif not self.plugged:
            self.open_failures += 1
            self.last_error = 'serial device /dev/x not found'
        return self._open

    def write(self, data):
        if not self.plugged:
            self._open = False
            self.io_errors += 1
            self.last_error = 'write failed'
            return False
        self._rx += self.emu.feed(data, self.clock())
        return True

    def read(self, max_bytes=4096):
        data, self._rx = self._rx, b''
        return data

    def flush(self):
        return self._open

    def close(self):
        self._open = False

    def pull(self):
        self.plugged = False
        self.emu.line_lost(self.clock())


def make(cfg=None, **emu_kw):
    clock = Clock()
    emu = VirtualSabertooth(**emu_kw)
    port = EmulatorPort(emu, clock)
    core = SabertoothDriverCore(cfg or SabertoothConfig(), port=port, clock=clock)
    return core, emu, port, clock


def run(core, clock, seconds, rate_hz=100.0):
    for _ in range(int(round(seconds * rate_hz))):
        clock.t += 1.0 / rate_hz
        core.step()


# -- volts -> value --------------------------------------------------------------------------
def test_volts_to_value_mapping_and_clamping():
    # 12 V of 24 V battery = half scale: round(0.5 * 2047) = round(1023.5) = 1024 (banker's
    # rounding gives 1024 because 1024 is even)
    assert volts_to_value(12.0, 24.0, 30.0) == 1024
    assert volts_to_value(-6.0, 24.0, 30.0) == round(-0.25 * 2047) == -512
    # voltage limit 5 V clamps first: 5/24*2047 = 426.46 -> 426
    assert volts_to_value(100.0, 24.0, 5.0) == 426
    assert volts_to_value(-100.0, 24.0, 5.0) == -426
    # limit above the battery: ratio clamped to +-1 -> full scale
    assert volts_to_value(30.0, 24.0, 33.0) == 2047
    # unknown reference or non-finite input: zero
    assert volts_to_value(5.0, None, 12.0) == 0
    assert volts_to_value(math.nan, 24.0, 12.0) == 0


def test_bus_sign_map_fixed_compensation():
    cfg = SabertoothConfig(wheel_addresses=[129, 128, 128], wheel_channels=[1, 2, 1],
                           wheel_signs=[1, -1, 1], compensation_mode='fixed',
                           fixed_compensation_v=20.0, voltage_limit_v=20.0).validate()
    bus = SabertoothBus(cfg)
    # 10 V / 20 V * 2047 = 1023.5 -> 1024; wheel y sign -1; 5 V -> 511.75 -> 512
    assert bus.wheel_values([10.0, 10.0, 5.0], {}) == [1024, -1024, 512]
    frames = p.PacketDecoder().feed(bus.motor_frames([1024, -1024, 512]))
    assert [(f.address, f.number, f.value) for f in frames] == [
        (129, 1, 1024), (128, 2, -1024), (128, 1, 512)]


def test_bus_battery_compensation_per_address():
    cfg = SabertoothConfig(voltage_limit_v=30.0).validate()
    bus = SabertoothBus(cfg)
    # x, y on 128 (battery 24 V), z on 129 (battery 12 V); 6 V -> 511.75 -> 512 and
    # 6/12*2047 = 1023.5 -> 1024
    assert bus.wheel_values([6.0, -6.0, 6.0], {128: 24.0, 129: 12.0}) == [512, -512, 1024]
    # battery below min_battery_v (6 V) is not trusted -> zero for that address
    assert bus.wheel_values([6.0, 6.0, 6.0], {128: 24.0, 129: 3.0}) == [512, 512, 0]


def test_gate_states_in_order_of_priority():
    gate = CommandGate(3, command_timeout_s=0.25)
    assert gate.output(0.0) == ((0.0, 0.0, 0.0), 'waiting for a fresh command')
    assert gate.accept([1, 2, 3], 0.0) == (True, '')
    assert gate.output(0.1) == ((1.0, 2.0, 3.0), 'ok')
    assert gate.output(0.3)[1] == 'command stale'
    gate.accept([1, 2, 3], 0.3)
    gate.writers_conflict = True
    assert gate.output(0.305)[1] == 'more than one publisher on wheels/voltage_cmd'
    gate.latch.message(True, 0.3)
    assert gate.output(0.31)[1] == 'estop'          # the e-stop first
    gate.latch.message(False, 0.31)
    assert gate.output(0.31)[1] == 'estop'          # false does not clear it
    assert gate.latch.reset(2.0)[0]
    gate.writers_conflict = False
    gate.link_restored()
    assert gate.output(0.32)[1] == 'waiting for a fresh command'
    assert gate.age_s(0.32) == math.inf


# -- end to end through the emulator ---------------------------------------------------------
def test_battery_readback_then_streaming_gives_commanded_voltages():
    core, emu, port, clock = make(battery_v=24.0)
    run(core, clock, 0.05)
    assert core.battery_v == {128: pytest.approx(24.0), 129: pytest.approx(24.0)}
    assert emu.timeout_s[128] == pytest.approx(0.1) and emu.timeout_s[129] == pytest.approx(0.1)
    core.set_command([3.0, -4.0, 5.0])
    run(core, clock, 0.05)
    v = emu.voltages()
    q = 24.0 / 2047   # one count
    assert v[(128, 1)] == pytest.approx(3.0, abs=q)
    assert v[(128, 2)] == pytest.approx(-4.0, abs=q)
    assert v[(129, 1)] == pytest.approx(5.0, abs=q)
    level, _msg, values = core.status()
    assert level == 0 and values['battery_v_128'] == '24.0'
    assert values['temperature_c_128_m1'] == '30'


def test_fixed_compensation_without_replies():
    cfg = SabertoothConfig(compensation_mode='fixed', fixed_compensation_v=24.0)
    core, emu, port, clock = make(cfg, battery_v=24.0, replies=False)
    run(core, clock, 0.02)
    core.set_command([12.0, 0.0, -12.0])
    run(core, clock, 0.02)
    assert emu.output_value(128, 1) == 1024 and emu.output_value(129, 1) == -1024


def test_no_battery_reading_outputs_zero_and_warns():
    core, emu, port, clock = make(replies=False)
    run(core, clock, 0.02)
    core.set_command([3.0, 3.0, 3.0])
    run(core, clock, 0.1)
    assert all(v == 0 for v in emu.values.values())
    level, msg, _ = core.status()
    assert level == 1 and 'battery' in msg


def test_stale_command_goes_to_zero():
    core, emu, port, clock = make()
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.2)          # command_timeout_s = 0.25: still fresh
    assert emu.output_value(128, 1) != 0
    run(core, clock, 0.1)          # now 0.3 s old
    assert all(v == 0 for v in emu.values.values())
    assert core.last_reason == 'command stale'
    # zero came from commands, not the Sabertooth's own timeout
    assert emu.events[-1][4] == 'command'


def test_estop_forces_zero_until_reset():
    core, emu, port, clock = make()
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.02)
    assert emu.output_value(128, 1) != 0
    assert core.on_estop(True) == 'latched'
    assert all(v == 0 for v in emu.values.values())     # written at once, not next period
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.05)
    assert all(v == 0 for v in emu.values.values())
    assert core.status()[0] == 1
    assert core.on_estop(False) == 'false'               # recorded, not cleared
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.05)
    assert all(v == 0 for v in emu.values.values())
    clock.t += 1.0                                       # no true for over 1 s
    ok, message = core.reset_estop()
    assert ok and message.startswith('e-stop cleared')
    run(core, clock, 0.02)
    assert all(v == 0 for v in emu.values.values())     # the old command is not resumed
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.02)
    assert emu.output_value(128, 1) != 0


@pytest.mark.parametrize('bad', [[1.0, 2.0], [1.0, 2.0, 3.0, 4.0], [1.0, math.nan, 0.0],
                                 [math.inf, 0.0, 0.0], 'abc', None])
def test_bad_command_rejected_counted_and_zeroes_output(bad):
    core, emu, port, clock = make()
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.02)
    ok, reason = core.set_command(bad)
    assert not ok and reason
    run(core, clock, 0.02)
    assert all(v == 0 for v in emu.values.values())
    assert core.gate.rejected == 1
    assert core.status()[2]['rejected_commands'] == 1


def test_no_resume_after_reconnect_without_fresh_command():
    cfg = SabertoothConfig(command_timeout_s=5.0)
    core, emu, port, clock = make(cfg)
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.05)
    assert emu.output_value(128, 1) != 0
    port.pull()
    run(core, clock, 0.3)
    assert all(v == 0 for v in emu.values.values())
    level, msg, values = core.status()
    assert level == 2 and values['link'] == 'down'
    port.plugged = True
    run(core, clock, 0.5)            # old command (0.85 s old < 5 s timeout) must NOT resume
    assert port.open_count == 2
    assert all(v == 0 for v in emu.values.values())
    assert emu.events[-1][4] == 'command'     # explicit zeros streamed after the reconnect
    assert emu.timeout_s[128] == pytest.approx(0.1)
    core.set_command([2.0, 2.0, 2.0])           # fresh command after the reconnect
    run(core, clock, 0.02)
    assert emu.output_value(128, 1) != 0


def test_shutdown_sends_zero():
    core, emu, port, clock = make()
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.02)
    assert core.shutdown()
    assert all(v == 0 for v in emu.values.values())
    assert emu.events[-1][4] == 'command'


def test_legacy_protocol_stream():
    cfg = SabertoothConfig(protocol='legacy', compensation_mode='fixed',
                           fixed_compensation_v=24.0, voltage_limit_v=24.0)
    core, emu, port, clock = make(cfg)
    run(core, clock, 0.02)
    assert emu.timeout_s[128] == pytest.approx(0.1)   # cmd 14, 1 unit
    core.set_command([12.0, -24.0, 0.0])
    run(core, clock, 0.02)
    # 12/24*127 = 63.5 -> 64 -> emulator 64/127*2047 = 1031.5 -> 1032 (banker's: 1032)
    assert emu.output_value(128, 1) == round(64 / 127 * 2047)
    assert emu.output_value(128, 2) == -2047


def test_emulator_timeout_stops_when_host_stops():
    core, emu, port, clock = make()
    run(core, clock, 0.05)
    core.set_command([2.0, 2.0, 2.0])
    run(core, clock, 0.02)
    last = clock.t
    clock.t += 0.5        # host dead: nothing sent
    emu.tick(clock.t)
    assert all(v == 0 for v in emu.values.values())
    t_stop = [e[0] for e in emu.events if e[4] == 'timeout']
    assert t_stop and max(t_stop) - last <= 0.1 + 1e-9


# -- serial transport on a real pty ----------------------------------------------------------
def test_serial_port_exclusive_nonblocking_and_reconnect(tmp_path):
    link = str(tmp_path / 'ttyTEST')
    pty = PtyPort(link)
    a = SerialPort(link, 115200, backoff_initial_s=0.01, backoff_max_s=0.04)
    assert a.ensure_open()
    assert a.read() == b''                       # non-blocking, nothing waiting
    assert not a.wait_readable(0.0)
    b = SerialPort(link, 115200, backoff_initial_s=0.2, backoff_max_s=2.0)
    assert not b.ensure_open()
    assert 'in use' in b.last_error
    assert a.write(b'\x80\x00\x40\x40')
    deadline = time.monotonic() + 2.0
    got = b''
    while len(got) < 4 and time.monotonic() < deadline:
        pty.wait_readable(0.05)
        got += pty.read()
    assert got == b'\x80\x00\x40\x40'
    pty.write(b'xyz')
    assert a.wait_readable(5.0)                   # bytes waiting (a reader thread's wait)
    deadline = time.monotonic() + 2.0
    got = b''
    while len(got) < 3 and time.monotonic() < deadline:
        got += a.read()
    assert got == b'xyz'
    pty.close()                                   # pull the cable
    deadline = time.monotonic() + 2.0
    while a.is_open and time.monotonic() < deadline:
        a.write(b'\x00')
        a.read()
    assert not a.is_open and a.io_errors >= 1
    assert not a.wait_readable(0.0)               # closed: nothing to wait for
    assert not a.ensure_open(time.monotonic() + 1.0)
    assert 'not found' in a.last_error and link in a.last_error
    pty.open()
    deadline = time.monotonic() + 2.0
    while not a.ensure_open() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert a.is_open and a.open_count == 2
    a.close()
    pty.close()


def test_serial_port_missing_device_backoff(tmp_path):
    clock = Clock()
    port = SerialPort(str(tmp_path / 'nope'), 9600, backoff_initial_s=0.1, backoff_max_s=0.4,
                      clock=clock)
    attempts = []
    for _ in range(200):                         # 2 s in 10 ms steps
        clock.t += 0.01
        before = port.open_failures
        port.ensure_open()
        if port.open_failures != before:
            attempts.append(round(clock.t - 100.0, 2))
    gaps = [round(b - a, 2) for a, b in zip(attempts, attempts[1:])]
    assert gaps[:4] == [0.1, 0.2, 0.4, 0.4]
    assert 'not found' in port.last_error


def test_serial_port_never_raises_on_broken_factory():
    def factory(**kw):
        raise serial.SerialException('could not open port: [Errno 13] Permission denied')
    port = SerialPort('/dev/whatever', 9600, 0.2, 2.0, serial_factory=factory)
    assert not port.ensure_open() and 'permission' in port.last_error
    assert port.read() == b'' and not port.write(b'x') and not port.flush()


def test_pty_symlink_follows_reopen(tmp_path):
    link = str(tmp_path / 'l')
    pty = PtyPort(link)
    first = os.readlink(link)
    pty.close()
    assert not os.path.lexists(link)
    pty.open()
    assert os.readlink(link) == pty.slave_path
    assert first.startswith('/dev/')
    pty.close()
