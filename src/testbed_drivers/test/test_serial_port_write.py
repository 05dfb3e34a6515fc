"""SerialPort.write on a real pseudo-terminal: a stall of the writing process is not a link
fault, a device that stopped reading is (within the time the SerialPort docstring gives).

The stalls are injected through the module's two I/O hooks (``_write_some``, ``_wait_writable``)
as 200 ms sleeps, four times the default 50 ms margin: pyserial's own write raised 'Write
timeout' for such a stall even after every byte had gone out. Durations are only bounded at
10 x the documented figure (the machine running the tests is shared).
"""
import os
import threading
import time

import pytest

from testbed_drivers import serial_port as sp
from testbed_drivers.emulators.pty_port import PtyPort
from testbed_drivers.serial_port import SerialPort

BAUD = 115200
STALL_S = 0.2
PACKET = bytes([0xF0, 0x28, 0x00, 0x10, 0x7F, 0x0F, 0x55, 0x2A])   # Sabertooth-sized


def documented_fault_s(port, n_bytes):
    """The SerialPort docstring's bound: wire time of the bytes plus write_timeout_s."""
    return n_bytes * 10.0 / port.baud + port.write_timeout_s


@pytest.fixture
def line(tmp_path):
    pty = PtyPort(str(tmp_path / 'ttyWRITE'))
    port = SerialPort(pty.path, BAUD, backoff_initial_s=0.2, backoff_max_s=2.0)
    assert port.ensure_open()
    yield pty, port
    port.close()
    pty.close()


def drain(pty, until_s=2.0, expect=None):
    """Everything the device side can read (until ``expect`` bytes or ``until_s`` passed)."""
    got = bytearray()
    deadline = time.monotonic() + until_s
    while time.monotonic() < deadline and (expect is None or len(got) < expect):
        if pty.wait_readable(0.05):
            got += pty.read(65536)
        elif expect is None:
            break
    return bytes(got)


def fill_line(port):
    """Write straight to the descriptor until the kernel's buffers of the line are full: the
    pty moves bytes on to the device's side in a kernel worker, so a full write buffer can have
    room again a moment later; fill again after a pause until nothing more goes in.
    """
    fd = port._ser.fileno()
    n = 0
    while True:
        added = 0
        while True:
            try:
                k = os.write(fd, b'\xAA' * 64)
            except BlockingIOError:
                break
            if k == 0:
                break
            added += k
        n += added
        if added == 0 and n > 0:
            return n
        time.sleep(0.05)


def test_stall_after_a_complete_write_is_not_a_fault(line, monkeypatch):
    pty, port = line
    real = sp._write_some

    def write_then_stall(fd, data):
        n = real(fd, data)
        time.sleep(STALL_S)            # descheduled right after the bytes went out
        return n
    monkeypatch.setattr(sp, '_write_some', write_then_stall)
    assert STALL_S > documented_fault_s(port, len(PACKET))
    assert port.write(PACKET)
    assert port.is_open and port.io_errors == 0 and port.last_error == ''
    assert port.bytes_written == len(PACKET)
    assert drain(pty, expect=len(PACKET)) == PACKET


def test_stall_while_waiting_for_room_is_not_a_fault(line, monkeypatch):
    """The line is full, the process is descheduled past the deadline while the device goes on
    reading: the attempt after the stall finds room, the write succeeds, every byte arrives.
    """
    pty, port = line
    filled = fill_line(port)
    assert filled > 0
    device_reads = threading.Event()
    stop = threading.Event()
    received = bytearray()

    def device():
        device_reads.wait(5.0)
        while not stop.is_set():
            if pty.wait_readable(0.02):
                received.extend(pty.read(65536))
    reader = threading.Thread(target=device, daemon=True)
    reader.start()
    real_wait = sp._wait_writable
    stalls = []

    def stall_then_wait(fd, timeout_s):
        stalls.append(timeout_s)
        device_reads.set()             # the device reads on while this process is stalled
        time.sleep(STALL_S)
        real_wait(fd, timeout_s)
    monkeypatch.setattr(sp, '_wait_writable', stall_then_wait)
    try:
        assert STALL_S > documented_fault_s(port, len(PACKET))
        ok = port.write(PACKET)
        deadline = time.monotonic() + 5.0
        while len(received) < filled + len(PACKET) and time.monotonic() < deadline:
            time.sleep(0.01)
    finally:
        stop.set()
        reader.join(2.0)
    assert stalls, 'the line was not full: no wait for room happened'
    assert ok, port.last_error
    assert port.is_open and port.io_errors == 0
    assert len(received) == filled + len(PACKET)
    assert bytes(received[-len(PACKET):]) == PACKET


def test_device_that_stopped_reading_is_a_fault_within_the_documented_time(line):
    pty, port = line
    chunk = b'\x55' * 1024
    sent = 0
    for _ in range(10000):             # far more than any pty buffer (about 20 KiB on Linux)
        t0 = time.monotonic()
        ok = port.write(chunk)
        took = time.monotonic() - t0
        if not ok:
            break
        sent += len(chunk)
    assert not ok, 'the line never filled up'
    assert took <= 10.0 * documented_fault_s(port, len(chunk)), took
    assert not port.is_open and port.io_errors == 1
    assert 'not reading' in port.last_error and pty.path in port.last_error
    assert port.bytes_written == sent
    assert len(drain(pty)) >= sent     # what was reported written did go out
    # the usual reconnect path afterwards: the port reopens after the back-off, counted from
    # the fault (some time after t0, the start of the failed write: at t0 the back-off has not
    # passed, however long the write and this process's scheduling took)
    assert not port.ensure_open(t0)
    assert port.ensure_open(time.monotonic() + port.backoff_initial_s) and port.open_count == 2


def test_pulled_cable_fails_the_write_at_once(line):
    pty, port = line
    assert port.write(PACKET)
    pty.close()
    t0 = time.monotonic()
    assert not port.write(PACKET)
    assert time.monotonic() - t0 <= 10.0 * documented_fault_s(port, len(PACKET))
    assert not port.is_open and port.io_errors == 1
    assert 'write failed' in port.last_error
