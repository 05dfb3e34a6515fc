"""The Jazzy ``main()`` of every node of this suite, written once.

``run_node(factory, args)``: init, build the node (a bad configuration -> one clear message on
stderr and exit code 2, no traceback), spin until SIGINT or SIGTERM, then call the node's
``shutdown()`` (safe outputs, e.g. 0 V) before ``destroy_node()`` and ``try_shutdown()``.

Signals: a note-only Python handler for SIGINT and SIGTERM is installed *before* rclpy.init.
rclpy's C handler chains to it, and then shuts the context down from its own thread, so spin
returns. With Python's default handler instead, KeyboardInterrupt can be raised inside the
message conversion of ``take_message``; pybind11 then reports ``RuntimeError: Unable to
convert call argument '0'`` while the context is still ok, and the node exits with code 1
(seen under load in CI; also ros/joint_state_publisher#117). testbed_drivers has the same
guard in its ``nodes/spin.py`` (it must not depend on this package).
"""
import ctypes
import gc
import os
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

from attitude_control.validation import ConfigError
from .executor import LeanExecutor

CONFIG_ERRORS = (ConfigError, InvalidParameterValueException, InvalidParameterTypeException,
                 ParameterUninitializedException, ValueError, OSError)

_signalled = threading.Event()


def _note_signal(signum, frame):   # noqa: ARG001 - signal handler signature
    _signalled.set()


def note_signals():
    """Install the note-only SIGINT/SIGTERM handlers (call before rclpy.init); returns the
    event they set, for tools that run their own loop instead of :func:`run_node`."""
    _signalled.clear()
    signal.signal(signal.SIGINT, _note_signal)
    signal.signal(signal.SIGTERM, _note_signal)
    return _signalled


def tune_process_for_latency():
    """Linux timer slack 1 ns (prctl PR_SET_TIMERSLACK), applied before rclpy.init so the
    threads DDS starts inherit it.

    The default 50 us slack delays every timed wait -- a timer's wake-up, a wait with a
    timeout -- by up to 50 us. Measured here: an rcl wait that times out at once takes 90 us
    with the default slack and 28 us with 1 ns. Where prctl does not exist nothing happens.
    """
    try:
        ctypes.CDLL(None).prctl(29, 1, 0, 0, 0)     # PR_SET_TIMERSLACK = 29
    except (OSError, AttributeError):
        pass


def set_realtime_priority(priority):
    """Run the calling thread under SCHED_FIFO at ``priority`` (Linux; 0: leave it alone).

    Threads started before the call (the DDS threads) keep normal scheduling. Returns
    (the scheduling in effect as text, '' or why FIFO was refused); refused without
    CAP_SYS_NICE or an rtprio limit (``/etc/security/limits.conf``), as for ros2_control's
    controller manager.
    """
    if priority <= 0:
        return 'SCHED_OTHER', ''
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (AttributeError, OSError) as exc:    # PermissionError; no sched_* off Linux
        return 'SCHED_OTHER', f'{type(exc).__name__}: {exc}'
    return f'SCHED_FIFO {priority}', ''


def freeze_startup_objects():
    """Move everything allocated at start-up out of the garbage collector's view (gc.freeze).

    A node holds ~10^5 long-lived objects after its imports; every full collection walked them
    all (8 ms for a bare rclpy process, measured), a pause every few hundred control periods.
    Frozen, a collection only walks what the loop itself allocated since.
    """
    gc.collect()
    gc.freeze()


def make_executor():
    """LeanExecutor (nodes/executor.py), or rclpy's own with ATTITUDE_EXECUTOR=standard.

    The switch exists for side-by-side benchmarks (bench/bench_graph.py) and for diagnosis.
    """
    kind = os.environ.get('ATTITUDE_EXECUTOR', 'lean')
    if kind == 'standard':
        return SingleThreadedExecutor()
    if kind != 'lean':
        raise ValueError(f'environment ATTITUDE_EXECUTOR: {kind!r} is not lean or standard')
    return LeanExecutor()


def run_node(factory, args=None, name='node'):
    """Run the node built by ``factory()``; returns the process exit code.

    rclpy.init installs the SIGINT and SIGTERM handlers (both shut the context down, so spin
    returns and the node's ``shutdown()`` runs).
    """
    tune_process_for_latency()
    note_signals()
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: B902 - e.g. an unreadable params file: one line, exit 2
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        return 2
    try:
        executor = make_executor()
    except ValueError as exc:
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    try:
        node = factory()
    except CONFIG_ERRORS as exc:
        rclpy.logging.get_logger(name).fatal(f'refusing to start: {exc}')
        print(f'{name}: refusing to start: {exc}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    freeze_startup_objects()
    try:
        rclpy.spin(node, executor=executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # Raised from take_message by a signal's race with shutdown (see the module
        # docstring): a normal shutdown. Any other RuntimeError propagates.
        if rclpy.ok() and not _signalled.is_set():
            raise
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)     # a second Ctrl-C must not cut cleanup
        shutdown = getattr(node, 'shutdown', None)
        if shutdown is not None:
            try:
                shutdown()
            except Exception:      # noqa: BLE001 - the context may be gone: best effort
                pass
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
