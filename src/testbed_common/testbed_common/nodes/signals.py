"""SIGINT and SIGTERM for the processes of this suite: note the signal, never raise.

Light on purpose (only ``signal`` and ``threading``; no rclpy): the console-script entry
points install these handlers before they import a node module (rclpy, numpy, numba: about a
second of imports), so a Ctrl-C at any moment of start-up is noted instead of raising
KeyboardInterrupt mid-import. The one runner uses them (:mod:`testbed_common.nodes.runner`,
which every node, the drivers too, runs through).

The first SIGINT or SIGTERM sets the event and calls the registered wakers (e.g.
``executor.wake``) so an executor that is between two waits returns at once. Every later one
is ignored: the handler stays installed and does nothing (a second Ctrl-C, or the SIGINT and
SIGTERM that ``ros2 launch`` sends after the terminal's, cannot cut the safe stop that
follows). The handler is not switched to SIG_IGN there: a signal already caught by the
C-level handler but not yet run by Python would make CPython print "Signal 15 ignored due to
race condition" with a traceback (bpo-43406). :func:`ignore`, which the runners call when
their clean-up begins, sets SIG_IGN in that order that has no such window: first the C-level
disposition (no new signal is caught), then CPython's own (which first runs what was caught),
so the interpreter's finalization, which resets a Python handler to the default action, leaves
them ignored to the end. Python runs a handler in the main thread between two bytecodes, so
one that is blocked in a wait notices the signal when that wait ends; the runners therefore
wait in short slices.
"""
import ctypes
import signal
import threading

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_event = threading.Event()
_received = []          # signal numbers, in the order their handler ran
_wakers = []
_ignoring = False


def _on_signal(signum, frame):   # noqa: ARG001 - signal handler signature
    if _event.is_set() or _ignoring:
        return                   # after the first, or in the clean-up: ignored
    _received.append(signum)
    _event.set()
    for wake in tuple(_wakers):
        try:
            wake()
        except Exception:     # noqa: BLE001 - e.g. an executor already shut down
            pass


def install():
    """Install the note-only handlers; returns the event.

    Idempotent and keeps what was noted, so the entry point and the runner may both call it.
    Only the main thread may set handlers: elsewhere nothing is installed.
    """
    if threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            signal.signal(sig, _on_signal)
    return _event


def ignore():
    """From now until the process exits, SIGINT and SIGTERM do nothing (the clean-up of a
    runner: no signal may cut the safe stop, nor kill the process while it finalizes).
    """
    global _ignoring
    _ignoring = True
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in SIGNALS:
        _c_ignore(sig)           # no new signal is caught from here ...
        signal.signal(sig, signal.SIG_IGN)   # ... and CPython runs what was before switching


def _c_ignore(sig):
    """SIG_IGN at the C level only (libc signal()), where the platform has it."""
    try:
        libc = ctypes.CDLL(None)
        libc.signal.restype = ctypes.c_void_p
        libc.signal.argtypes = (ctypes.c_int, ctypes.c_void_p)
        libc.signal(int(sig), 1)            # SIG_IGN == (void (*)(int)) 1
    except (OSError, AttributeError):
        pass


def signalled():
    """True once SIGINT or SIGTERM has arrived (and its handler ran)."""
    return _event.is_set()


def received():
    """The signal numbers noted so far (at most one: the rest are ignored)."""
    return list(_received)


def add_waker(wake):
    """Call ``wake()`` (no arguments) from the handler of the first signal."""
    _wakers.append(wake)


def remove_waker(wake):
    """Undo :func:`add_waker` (no error if absent)."""
    try:
        _wakers.remove(wake)
    except ValueError:
        pass
