"""The Jazzy ``main()`` of every node of this suite, written once.

``run_node(factory, args)``: init, build the node (a bad configuration -> one clear message on
stderr and exit code 2, no traceback), spin until SIGINT or SIGTERM, then call the node's
``shutdown()`` (safe outputs, e.g. 0 V) before ``destroy_node()`` and ``try_shutdown()``.
"""
import signal
import sys

import rclpy
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.executors import ExternalShutdownException

from attitude_control.validation import ConfigError

CONFIG_ERRORS = (ConfigError, InvalidParameterValueException, InvalidParameterTypeException,
                 ParameterUninitializedException, ValueError, OSError)


def run_node(factory, args=None, name='node'):
    """Run the node built by ``factory()``; returns the process exit code.

    rclpy.init installs the SIGINT and SIGTERM handlers (both shut the context down, so spin
    returns and the node's ``shutdown()`` runs).
    """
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
        # A signal can shut the context down while the executor takes a message; rclpy then
        # raises RuntimeError from take_message: a normal shutdown. Anything else propagates.
        if rclpy.ok():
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
