"""Console-script entry points of testbed_drivers (:func:`testbed_common.nodes.entry.run_main`:
a Ctrl-C at any moment of start-up ends the process cleanly).
"""
from testbed_common.nodes.entry import run_main


def sabertooth_driver():
    """Console script ``sabertooth_driver``."""
    return run_main('testbed_drivers.nodes.sabertooth_driver')


def sensor_link_driver():
    """Console script ``sensor_link_driver``."""
    return run_main('testbed_drivers.nodes.sensor_link_driver')
