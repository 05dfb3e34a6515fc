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
import signal
import sys
import threading

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException

from attitude_control.validation import ConfigError

CONFIG_ERRORS = (ConfigError, InvalidParameterValueException, InvalidParameterTypeException,
                 ParameterUninitializedException, ValueError, OSError)

_signalled = threading.Event()


def _note_signal(signum, frame):   # noqa: ARG001 - signal handler signature
    _signalled.set()


def run_node(factory, args=None, name='node'):
    """Run the node built by ``factory()``; returns the process exit code.

    rclpy.init installs the SIGINT and SIGTERM handlers (both shut the context down, so spin
    returns and the node's ``shutdown()`` runs).
    """
    _signalled.clear()
    signal.signal(signal.SIGINT, _note_signal)
    signal.signal(signal.SIGTERM, _note_signal)
    try:
        rclpy.init(args=args)
    except Exception as exc:  # noqa: B902 - e.g. an unreadable params file: one line, exit 2
        print(f'[FATAL] [{name}]: cannot start: {exc}', file=sys.stderr, flush=True)
        return 2
    try:
        node = factory()
    except CONFIG_ERRORS as exc:
        rclpy.logging.get_logger(name).fatal(f'refusing to start: {exc}')
        print(f'{name}: refusing to start: {exc}', file=sys.stderr, flush=True)
        rclpy.try_shutdown()
        return 2
    try:
        rclpy.spin(node)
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
