"""Robust serial transport shared by the testbed drivers (no rclpy).

:class:`SerialPort` wraps pyserial with the behaviour every driver on this testbed needs:

* exclusive open (``exclusive=True``: a POSIX ``flock``, a second opener gets a clear error);
* non-blocking reads (:meth:`SerialPort.read` returns whatever bytes are waiting, maybe ``b''``),
  and :meth:`SerialPort.wait_readable` to block until bytes arrive (a reader thread);
* never raises on I/O: any failure closes the port, is counted and kept in
  :attr:`SerialPort.last_error` as a readable sentence (e.g. a missing device names the path);
* reconnect with exponential back-off: call :meth:`SerialPort.ensure_open` periodically (e.g.
  from a timer); it reopens only when the back-off delay has elapsed. The delays have no
  default here: each driver passes its parameters' (the schemas of
  :mod:`testbed_drivers.sabertooth.parameters` and :mod:`testbed_drivers.sensor_link.parameters`
  are the one place of a default);
* :attr:`SerialPort.open_count` increases on every successful open, so a caller can detect a
  reconnect and re-initialise the device (and refuse to resume stale commands);
* writes judge the device, not the scheduler (:meth:`SerialPort.write`): a write fails only if
  bytes are still unwritten after the time the wire needs for them plus a margin, so a process
  that is descheduled in the middle of a write (a loaded PC) does not count as a lost link.

Example::

    port = SerialPort('/dev/testbed_sensors', 115200, backoff_initial_s=0.2, backoff_max_s=2.0)
    if port.ensure_open() and port.wait_readable(0.05):
        data = port.read()
        port.write(b'...')
    diagnostics_values = port.stats()

Times are in seconds from ``clock`` (default ``time.monotonic``); the write deadline is always
on ``time.monotonic`` (an injected test clock need not advance while a write waits).
"""
import errno
import os
import select
import time

import serial


class SerialPort:
    """A pyserial port that never raises on I/O errors and reconnects with back-off.

    Write fault time: a device that has stopped reading (its input buffer full, the kernel's
    buffer of the line full) makes :meth:`write` return False -- a link fault, the port is
    closed -- at most ``len(data) * 10 / baud + write_timeout_s`` after the call (0.05 s plus
    under 1 ms for a Sabertooth packet at 115200 bit/s), plus whatever the scheduler adds.
    A device that is gone (EIO, a pulled cable) fails the write at once.

    Args:
        port: device path (e.g. ``/dev/testbed_sabertooth``).
        baud: baud rate in bit/s.
        backoff_initial_s: first delay between failed open attempts, seconds.
        backoff_max_s: upper bound of the doubling delay, seconds.
        write_timeout_s: margin of a write over its wire time, seconds (see :meth:`write`).
        exclusive: open with an exclusive lock (default True).
        clock: monotonic time source returning seconds.
        serial_factory: callable building the pyserial object (for tests).

    """

    def __init__(self, port, baud, backoff_initial_s, backoff_max_s,
                 write_timeout_s=0.05, exclusive=True, clock=time.monotonic,
                 serial_factory=serial.Serial):
        self.port = port
        self.baud = int(baud)
        self.backoff_initial_s = float(backoff_initial_s)
        self.backoff_max_s = float(backoff_max_s)
        self.write_timeout_s = float(write_timeout_s)
        self.exclusive = exclusive
        self._clock = clock
        self._factory = serial_factory
        self._ser = None
        self._backoff_s = self.backoff_initial_s
        self._next_attempt = 0.0
        self.last_error = ''
        self.open_count = 0
        self.open_failures = 0
        self.io_errors = 0
        self.bytes_written = 0
        self.bytes_read = 0

    @property
    def is_open(self):
        """True while the device is open and usable."""
        return self._ser is not None

    def _describe(self, exc):
        err = getattr(exc, 'errno', None)
        text = str(exc)
        if err == errno.ENOENT or 'No such file' in text:
            return (f'serial device {self.port} not found (unplugged? udev rule missing?); '
                    f'retrying')
        if err == errno.EACCES or 'Permission denied' in text:
            return (f'permission denied on {self.port} (add the user to group dialout); '
                    f'retrying')
        if 'exclusively lock' in text or err in (errno.EAGAIN, errno.EWOULDBLOCK, errno.EBUSY):
            return f'{self.port} is in use by another process (exclusive lock); retrying'
        return f'{self.port}: {text}'

    def ensure_open(self, now=None):
        """Open the port if it is closed and the back-off delay has passed; return is_open."""
        if self._ser is not None:
            return True
        now = self._clock() if now is None else now
        if now < self._next_attempt:
            return False
        try:
            ser = self._factory(port=self.port, baudrate=self.baud, timeout=0,
                                write_timeout=self.write_timeout_s, exclusive=self.exclusive)
        except (serial.SerialException, OSError, ValueError) as exc:
            self.open_failures += 1
            self.last_error = self._describe(exc)
            self._next_attempt = now + self._backoff_s
            self._backoff_s = min(self.backoff_max_s, self._backoff_s * 2.0)
            return False
        try:
            ser.reset_input_buffer()
        except (serial.SerialException, OSError):
            pass
        self._ser = ser
        self._backoff_s = self.backoff_initial_s
        self.open_count += 1
        self.last_error = ''
        return True

    def _fail(self, what, exc):
        self.io_errors += 1
        self.last_error = f'{what} failed on {self.port}: {exc}'
        self.close()
        now = self._clock()
        self._next_attempt = now + self._backoff_s
        self._backoff_s = min(self.backoff_max_s, self._backoff_s * 2.0)

    def read(self, max_bytes=4096):
        """Return the bytes waiting (non-blocking, possibly ``b''``); ``b''`` if closed."""
        if self._ser is None:
            return b''
        try:
            data = self._ser.read(max_bytes)
        except (serial.SerialException, OSError, TypeError) as exc:
            # pyserial raises TypeError internally in rare races when the fd was closed.
            self._fail('read', exc)
            return b''
        self.bytes_read += len(data)
        return data

    def wait_readable(self, timeout_s):
        """Block up to ``timeout_s`` seconds until bytes are waiting; False if the port is
        closed or nothing arrived.

        True also when the device has failed (a pulled cable makes the descriptor readable),
        so that the next :meth:`read` reports the failure and closes the port. A port object
        without a descriptor (a test double) is always reported readable.
        """
        ser = self._ser
        if ser is None:
            return False
        fileno = getattr(ser, 'fileno', None)
        if fileno is None:
            return True
        try:
            readable, _, _ = select.select([fileno()], [], [], timeout_s)
        except (serial.SerialException, OSError, ValueError, TypeError):
            return True     # read() reports it
        return bool(readable)

    def write(self, data):
        """Write all of ``data``; return True on success, False (port closed) on error.

        The bytes go out with ``os.write`` on the port's non-blocking descriptor. Only while
        some remain unwritten (the line's buffer is full) does the call wait for the device to
        take more, until a deadline of ``len(data) * 10 / baud + write_timeout_s`` on the
        monotonic clock; it fails if bytes are still unwritten after one last attempt past that
        deadline. So a complete write never fails, and a process that was descheduled for
        longer than the deadline (while the device went on reading) finds room on its next
        attempt and succeeds, whereas a device that stopped reading still has none. (pyserial's
        own write checks its timeout on the wall clock even after every byte was written, so a
        stall of the writer there looked like a lost link.)
        """
        if self._ser is None:
            return False
        fileno = getattr(self._ser, 'fileno', None)
        if fileno is None:
            return self._write_via_pyserial(data)   # a port object without a descriptor
        try:
            fd = fileno()
        except (serial.SerialException, OSError, ValueError) as exc:
            self._fail('write', exc)
            return False
        view = memoryview(bytes(data))
        deadline = time.monotonic() + len(view) * 10.0 / self.baud + self.write_timeout_s
        done = 0
        while True:
            try:
                done += _write_some(fd, view[done:])
            except OSError as exc:
                self._fail('write', exc)
                return False
            if done >= len(view):
                break
            left = deadline - time.monotonic()
            if left <= 0.0:
                # checked only after a write attempt: a stall of this process past the
                # deadline gets that attempt before the device is blamed
                self._fail('write', f'device not reading: {len(view) - done} of {len(view)} '
                                    f'bytes unwritten after {self.write_timeout_s:g} s beyond '
                                    f'their wire time')
                return False
            try:
                _wait_writable(fd, left)
            except (OSError, ValueError) as exc:
                self._fail('write', exc)
                return False
        self.bytes_written += len(view)
        return True

    def _write_via_pyserial(self, data):
        try:
            n = self._ser.write(data)
        except (serial.SerialException, OSError) as exc:
            self._fail('write', exc)
            return False
        if n is not None and n != len(data):
            self._fail('write', f'short write {n}/{len(data)} bytes')
            return False
        self.bytes_written += len(data)
        return True

    def flush(self):
        """Wait until written bytes are transmitted (tcdrain); False (port closed) on error."""
        if self._ser is None:
            return False
        try:
            self._ser.flush()
        except (serial.SerialException, OSError) as exc:
            self._fail('flush', exc)
            return False
        return True

    def close(self):
        """Close the port (idempotent, never raises)."""
        ser, self._ser = self._ser, None
        if ser is not None:
            try:
                ser.close()
            except (serial.SerialException, OSError):
                pass

    def stats(self):
        """Return a dict of counters and state, ready for diagnostics key/values."""
        return {
            'port': self.port,
            'baud': self.baud,
            'open': self.is_open,
            'open_count': self.open_count,
            'open_failures': self.open_failures,
            'io_errors': self.io_errors,
            'bytes_written': self.bytes_written,
            'bytes_read': self.bytes_read,
            'last_error': self.last_error,
        }


def _write_some(fd, data):
    """Bytes of ``data`` the non-blocking ``fd`` took now (0 if its buffer is full)."""
    try:
        return os.write(fd, data)
    except (BlockingIOError, InterruptedError):
        return 0


def _wait_writable(fd, timeout_s):
    """Block up to ``timeout_s`` seconds until ``fd`` can take bytes (a hook for tests)."""
    select.select([], [fd], [], timeout_s)


def device_exists(path):
    """Return True if ``path`` exists (follows symlinks such as udev names)."""
    return os.path.exists(path)
