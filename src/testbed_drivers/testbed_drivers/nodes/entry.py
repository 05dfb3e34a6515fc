"""Console-script entry points that a Ctrl-C at any moment of start-up stops cleanly.

A console script imports its target module before calling it; pointed straight at a driver
module, that is the whole import of rclpy and numpy under Python's default SIGINT handler (a
Ctrl-C raised KeyboardInterrupt mid-import: a traceback, exit code 1). These functions import
only :mod:`.spin` (light), install its note-only handlers, then import the driver module and
call its ``main()``; a signal noted during the imports ends the process with exit code 0.
Only the interpreter's own start-up (before this module runs) is left to Python's defaults.
"""
from .spin import run_main


def sabertooth_driver():
    """Console script ``sabertooth_driver``."""
    return run_main('testbed_drivers.nodes.sabertooth_driver')


def sensor_link_driver():
    """Console script ``sensor_link_driver`` (its ``main()`` exits non-zero itself)."""
    return run_main('testbed_drivers.nodes.sensor_link_driver')
