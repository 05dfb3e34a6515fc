"""Console-script entry points of attitude_control (:func:`testbed_common.nodes.entry.run_main`:
a Ctrl-C at any moment of start-up ends the process cleanly).
"""
from testbed_common.nodes.entry import run_main


def controller():
    """Console script ``controller``."""
    return run_main('attitude_control.nodes.controller_node')


def estimator():
    """Console script ``estimator``."""
    return run_main('attitude_control.nodes.estimator_node')
