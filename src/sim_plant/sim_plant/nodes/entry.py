"""Console-script entry point of the plant (:func:`testbed_common.nodes.entry.run_main`: a
Ctrl-C at any moment of start-up ends the process cleanly).
"""
from testbed_common.nodes.entry import run_main


def plant():
    """Console script ``plant``."""
    return run_main('sim_plant.nodes.plant_node')
