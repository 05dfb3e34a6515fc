"""ament_python package testbed_drivers."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'testbed_drivers'
here = os.path.dirname(os.path.abspath(__file__))


def rel(*parts):
    """Return a glob of files relative to this setup.py (colcon runs it from elsewhere)."""
    return sorted(os.path.relpath(f, here) for f in glob(os.path.join(here, *parts)))


setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/launch', rel('launch', '*.launch.py')),
        ('share/' + package_name + '/config', rel('config', '*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Testbed suite maintainers',
    maintainer_email='testbed@example.org',
    description=(
        'Hardware drivers for the testbed: Sabertooth 2x32 serial motor drivers and the '
        'GY-80/encoder sensor microcontroller link, with serial-level emulators.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'sensor_link_driver = testbed_drivers.nodes.entry:sensor_link_driver',
            'virtual_sensor_mcu = testbed_drivers.emulators.virtual_mcu:main',
            'sabertooth_driver = testbed_drivers.nodes.entry:sabertooth_driver',
            'virtual_sabertooth = testbed_drivers.emulators.virtual_sabertooth:main',
        ],
    },
)
