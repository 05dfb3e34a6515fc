"""Pseudo-terminal helper for serial-level emulators (no rclpy).

:class:`PtyPort` owns the *master* side of a pty (``os.openpty``). The driver under test opens
the *slave* side like a real serial device: use :attr:`PtyPort.path`, which is the optional
stable symlink ``link_path`` (kept across :meth:`PtyPort.reopen`) or else the slave
``/dev/pts/N`` name.

* :meth:`read` is non-blocking (``b''`` when nothing is waiting or the pty is closed),
  :meth:`wait_readable` blocks up to a timeout, :meth:`write` never blocks (bytes that do not
  fit are dropped, like a line with nobody listening).
* :meth:`close` emulates a pulled cable: the master and the helper's own slave descriptor are
  closed, the symlink is removed; the client's reads/writes then fail with EIO and reopening
  the symlink fails with ENOENT. :meth:`reopen` plugs a fresh pty in under the same symlink.
* The helper keeps its own slave descriptor open while open, so a client that closes (or is
  killed) does not hang up the master.
"""
import os
import select
import tty


class PtyPort:
    """Master side of a pseudo-terminal with an optional stable symlink.

    Args:
        link_path: optional path of a symlink to the slave device (stable across reopen).

    """

    def __init__(self, link_path=None):
        self.link_path = link_path
        self.master_fd = None
        self._slave_fd = None
        self.slave_path = None
        self.open()

    @property
    def path(self):
        """Device path the client should open (symlink if given, else the slave name)."""
        return self.link_path or self.slave_path

    @property
    def is_open(self):
        """True while the pty exists ('cable plugged in')."""
        return self.master_fd is not None

    def open(self):
        """Create the pty (raw mode, non-blocking master) and point the symlink at it."""
        if self.master_fd is not None:
            return
        master, slave = os.openpty()
        tty.setraw(slave)
        os.set_blocking(master, False)
        self.master_fd, self._slave_fd = master, slave
        self.slave_path = os.ttyname(slave)
        if self.link_path:
            tmp = f'{self.link_path}.tmp{os.getpid()}'
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
            os.symlink(self.slave_path, tmp)
            os.replace(tmp, self.link_path)

    def close(self):
        """Remove the symlink and close the pty (the client sees a disconnect)."""
        if self.link_path:
            try:
                os.unlink(self.link_path)
            except FileNotFoundError:
                pass
        for fd in (self.master_fd, self._slave_fd):
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
        self.master_fd = self._slave_fd = None

    def reopen(self):
        """Close (if open) and create a new pty under the same symlink."""
        self.close()
        self.open()

    def wait_readable(self, timeout_s):
        """Block up to ``timeout_s`` seconds for input; True if bytes are waiting."""
        if self.master_fd is None:
            return False
        try:
            r, _, _ = select.select([self.master_fd], [], [], timeout_s)
        except (OSError, ValueError):
            return False
        return bool(r)

    def read(self, max_bytes=4096):
        """Return waiting bytes without blocking (``b''`` if none or closed)."""
        if self.master_fd is None:
            return b''
        try:
            return os.read(self.master_fd, max_bytes)
        except (BlockingIOError, InterruptedError):
            return b''
        except OSError:
            return b''

    def write(self, data):
        """Write ``data`` without blocking; return the number of bytes accepted."""
        if self.master_fd is None or not data:
            return 0
        try:
            return os.write(self.master_fd, data)
        except (BlockingIOError, InterruptedError):
            return 0
        except OSError:
            return 0
