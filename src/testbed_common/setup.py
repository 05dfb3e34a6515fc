"""ament_python package testbed_common: the metadata is in setup.cfg."""
from setuptools import setup

setup()
