"""Console-script entry point of the plant that a Ctrl-C at any moment of start-up stops
cleanly: attitude_control's light entry helper (:func:`attitude_control.nodes.entry.run_main`)
installs the note-only signal handlers before the node module (rclpy, numpy, numba) is
imported; a signal noted during the imports ends the process with exit code 0.
"""
from attitude_control.nodes.entry import run_main


def plant():
    """Console script ``plant``."""
    return run_main('sim_plant.nodes.plant_node')
