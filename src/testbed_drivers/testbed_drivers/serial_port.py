"""Robust serial transport shared by the testbed drivers (no rclpy).

:class:`SerialPort` wraps pyserial with the behaviour every driver on this testbed needs:

* exclusive open (``exclusive=True``: a POSIX ``flock``, a second opener gets a clear error);
* non-blocking reads (:meth:`SerialPort.read` returns whatever bytes are waiting, maybe ``b''``);
* never raises on I/O: any failure closes the port, is counted and kept in
  :attr:`SerialPort.last_error` as a readable sentence (e.g. a missing device names the path);
* reconnect with exponential back-off: call :meth:`SerialPort.ensure_open` periodically (e.g.
  from a timer); it reopens only when the back-off delay has elapsed;
* :attr:`SerialPort.open_count` increases on every successful open, so a caller can detect a
  reconnect and re-initialise the device (and refuse to resume stale commands).

Example::

    port = SerialPort('/dev/testbed_sensors', 115200)
    if port.ensure_open():
        data = port.read()
        port.write(b'...')
    diagnostics_values = port.stats()

Times are in seconds from ``clock`` (default ``time.monotonic``).
"""
import errno
import os
import time

import serial


class SerialPort:
    """A pyserial port that never raises on I/O errors and reconnects with back-off.

    Args:
        port: device path (e.g. ``/dev/testbed_sabertooth``).
        baud: baud rate in bit/s.
        backoff_initial_s: first delay between failed open attempts, seconds.
        backoff_max_s: upper bound of the doubling delay, seconds.
        write_timeout_s: longest a write may block before it counts as an error, seconds.
        exclusive: open with an exclusive lock (default True).
        clock: monotonic time source returning seconds.
        serial_factory: callable building the pyserial object (for tests).

    """

    def __init__(self, port, baud, backoff_initial_s=0.2, backoff_max_s=5.0,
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

    def write(self, data):
        """Write all of ``data``; return True on success, False (port closed) on error."""
        if self._ser is None:
            return False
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


def device_exists(path):
    """Return True if ``path`` exists (follows symlinks such as udev names)."""
    return os.path.exists(path)
