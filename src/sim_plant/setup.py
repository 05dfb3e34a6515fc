"""ament_python package sim_plant."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'sim_plant'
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
        'Simulated 3-DOF air-bearing testbed: rigid body, three reaction wheels on DC '
        'motors, disturbances, GY-80 and encoder models, and the plant node.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'plant = sim_plant.nodes.entry:plant',
        ],
    },
)
