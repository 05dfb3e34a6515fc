"""ament_python package sim_plant: the metadata is in setup.cfg."""
from setuptools import setup

setup()
