"""ament_python package attitude_control: the metadata is in setup.cfg."""
from setuptools import setup

setup()
