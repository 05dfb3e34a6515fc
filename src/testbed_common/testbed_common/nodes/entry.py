"""Console-script entry points that a Ctrl-C at any moment of start-up stops cleanly.

A console script imports its target module before calling it. Pointed straight at a node
module, that is about a second of imports (rclpy, numpy, numba) under Python's default
SIGINT handler: a Ctrl-C then raises KeyboardInterrupt mid-import (a traceback, exit code 1).
:func:`run_main` is light: it installs the note-only handlers of
:mod:`testbed_common.nodes.signals` first, then imports the node module and calls its
``main()``; a signal noted during the imports ends the process with exit code 0 before any
node starts. Every package's ``nodes/entry.py`` names its console scripts with it.

Only the interpreter's own start-up (before this module runs) is left to Python's
defaults. ``python -m <node module>`` imports the module itself, so it has the default
behaviour during its imports.
"""
import importlib

from testbed_common.nodes import signals


def run_main(module, attr='main'):
    """Install the handlers, import ``module`` and return ``module.attr()`` (its exit code), or
    0 if SIGINT/SIGTERM arrived during the imports.
    """
    signals.install()
    mod = importlib.import_module(module)
    signals.install()            # again: in case an import replaced a handler
    if signals.signalled():
        return 0
    return getattr(mod, attr)()
