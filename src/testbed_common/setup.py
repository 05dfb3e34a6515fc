"""ament_python package testbed_common."""
from setuptools import find_packages, setup

package_name = 'testbed_common'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='Testbed suite maintainers',
    maintainer_email='testbed@example.org',
    description='Shared by every testbed package: the parameter schema engine.',
    license='Apache-2.0',
    tests_require=['pytest'],
    entry_points={'console_scripts': []},
)
