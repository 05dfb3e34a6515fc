"""ament_python package testbed_bringup."""
from glob import glob
import os

from setuptools import find_packages, setup

package_name = 'testbed_bringup'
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
        ('share/' + package_name + '/config', rel('config', '*.yaml') + rel('config', '*.xml')),
        ('share/' + package_name + '/config/params', rel('config', 'params', '*.yaml')),
        ('share/' + package_name + '/config/scenarios', rel('config', 'scenarios', '*.yaml')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Testbed suite maintainers',
    maintainer_email='testbed@example.org',
    description=(
        'Composition of the testbed suite: launch files, installed parameter files, the '
        'scenario runner, metrics, plots and the main job.'
    ),
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={
        'console_scripts': [
            'testbed-scenario = testbed_bringup.scenario_cli:main',
            'testbed-main = testbed_bringup.main_job:main',
            'testbed-launch = testbed_bringup.launcher:main',
            'testbed-record = testbed_bringup.nodes.bag_recorder:main',
            'testbed-play = testbed_bringup.nodes.bag_player:main',
            'testbed-evaluate = testbed_bringup.evaluate_cli:main',
            'testbed-replay = testbed_bringup.replay_cli:main',
            'emulated_hardware = testbed_bringup.nodes.entry:emulated_hardware',
        ],
    },
)
