"""Spin a driver node until SIGINT/SIGTERM, without a spurious crash on shutdown.

The race (seen under load in CI, and reported as ros/joint_state_publisher#117): rclpy's C
signal handler chains to Python's, whose default SIGINT handler raises KeyboardInterrupt at
the next bytecode. If that bytecode is inside the message conversion of ``take_message``,
pybind11 turns it into ``RuntimeError: Unable to convert call argument '0'`` while the
context is still ok (rclpy shuts it down from its own thread a moment later), and the node
exits with code 1 and a traceback. Installed *before* ``rclpy.init``, ``record_signals``
puts a Python handler there that only notes the signal, so nothing is raised mid-take;
rclpy still shuts the context down and ``spin`` returns through ExternalShutdownException.
"""
import signal
import threading

import rclpy
from rclpy.executors import ExternalShutdownException

_signalled = threading.Event()


def _note(signum, frame):   # noqa: ARG001 - signal handler signature
    _signalled.set()


def record_signals():
    """Install the note-only Python handlers for SIGINT and SIGTERM; call before rclpy.init."""
    _signalled.clear()
    signal.signal(signal.SIGINT, _note)
    signal.signal(signal.SIGTERM, _note)


def signalled():
    """True once SIGINT or SIGTERM has arrived."""
    return _signalled.is_set()


def spin_until_signal(node, executor=None):
    """Spin ``node`` until the context is shut down; re-raise only errors not due to a signal."""
    try:
        rclpy.spin(node, executor=executor)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        if rclpy.ok() and not signalled():
            raise
