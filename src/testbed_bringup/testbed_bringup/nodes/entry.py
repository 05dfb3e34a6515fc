"""Console-script entry point of the emulated-hardware node that a Ctrl-C at any moment of
start-up stops cleanly: attitude_control's light entry helper
(:func:`attitude_control.nodes.entry.run_main`) installs the note-only signal handlers before
the node module is imported; a signal noted during the imports ends the process with exit
code 0.
"""
from attitude_control.nodes.entry import run_main


def emulated_hardware():
    """Console script ``emulated_hardware``."""
    return run_main('testbed_bringup.nodes.emulated_hardware')
