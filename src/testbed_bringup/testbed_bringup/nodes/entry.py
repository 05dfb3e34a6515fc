"""Console-script entry point of the emulated-hardware node
(:func:`testbed_common.nodes.entry.run_main`: a Ctrl-C at any moment of start-up ends the
process cleanly).
"""
from testbed_common.nodes.entry import run_main


def emulated_hardware():
    """Console script ``emulated_hardware``."""
    return run_main('testbed_bringup.nodes.emulated_hardware_node')
