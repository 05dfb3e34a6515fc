"""ament_python package testbed_drivers: the metadata is in setup.cfg."""
from setuptools import setup

setup()
