"""Console-script entry points that a Ctrl-C at any moment of start-up stops cleanly.

A console script imports its target module before calling it. Pointed straight at a node
module, that is about a second of imports (rclpy, numpy, numba) under Python's default
SIGINT handler: a Ctrl-C then raises KeyboardInterrupt mid-import (a traceback, exit code 1).
These functions are light: they install the note-only handlers of
:mod:`testbed_common.nodes.signals` first, then import the node module and call its
``main()``; a signal noted during the imports ends the process with exit code 0 before any
node starts.

Only the interpreter's own start-up (before this module runs, ~30 ms) is left to Python's
defaults. ``python -m <node module>`` imports the module itself, so it has the default
behaviour during its imports.
"""
import importlib

from testbed_common.nodes import signals


def run_main(module, attr='main'):
    """Install the handlers, import ``module`` and return ``module.attr()`` (its exit code), or
    0 if SIGINT/SIGTERM arrived during the imports."""
    signals.install()
    mod = importlib.import_module(module)
    signals.install()            # again: in case an import replaced a handler
    if signals.signalled():
        return 0
    return getattr(mod, attr)()


def controller():
    """Console script ``controller``."""
    return run_main('attitude_control.nodes.controller_node')


def estimator():
    """Console script ``estimator``."""
    return run_main('attitude_control.nodes.estimator_node')
