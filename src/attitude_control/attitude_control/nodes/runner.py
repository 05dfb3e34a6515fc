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
                 ParameterUninitializedException, ValueError)


def run_node(factory, args=None, name='node'):
    """Run the node built by ``factory()``; returns the process exit code."""
    rclpy.init(args=args)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    try:
        node = factory()
    except CONFIG_ERRORS as exc:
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
        shutdown = getattr(node, 'shutdown', None)
        if shutdown is not None:
            try:
                shutdown()
            except Exception:      # noqa: BLE001 - the context may be gone: best effort
                pass
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
