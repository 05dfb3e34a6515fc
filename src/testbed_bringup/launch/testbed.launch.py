"""The whole testbed: ``ros2 launch testbed_bringup testbed.launch.py plant:=sim|hardware``.

Arguments: ``plant`` (sim, hardware, emulated), ``estimator`` (true: estimate the attitude from
the raw IMU even in simulation), ``time_mode`` (realtime or lockstep, simulation only),
``namespace`` (to hold a second testbed). The node set comes from testbed_bringup.graph, the
same description the venv launcher ``testbed-launch`` uses; parameters from share/testbed_bringup/
config (the repository's config/ folder).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from testbed_bringup.graph import graph_nodes, PLANTS, TIME_MODES


def _nodes(context):
    plant = LaunchConfiguration('plant').perform(context)
    estimator = LaunchConfiguration('estimator').perform(context).lower() in ('1', 'true')
    time_mode = LaunchConfiguration('time_mode').perform(context)
    namespace = LaunchConfiguration('namespace').perform(context)
    return [Node(package=spec.package, executable=spec.executable, name=spec.name,
                 namespace=namespace, output='screen',
                 parameters=list(spec.params_files) + ([spec.params] if spec.params else []))
            for spec in graph_nodes(plant, estimator, time_mode)]


def generate_launch_description():
    """Launch description of the testbed graph."""
    return LaunchDescription([
        DeclareLaunchArgument('plant', default_value='sim', choices=list(PLANTS),
                              description='sim (simulated plant), hardware (drivers) or '
                                          'emulated (drivers on emulated serial ports)'),
        DeclareLaunchArgument('estimator', default_value='false', choices=['true', 'false'],
                              description='run the attitude estimator on the raw IMU topics'),
        DeclareLaunchArgument('time_mode', default_value='realtime', choices=list(TIME_MODES),
                              description='simulation pacing: wall clock or lockstep'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of all testbed topics'),
        OpaqueFunction(function=_nodes),
    ])
