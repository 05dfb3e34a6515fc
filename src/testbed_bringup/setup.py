"""ament_python package testbed_bringup: the metadata is in setup.cfg."""
from setuptools import setup

setup()
